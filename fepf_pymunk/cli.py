"""`python -m fepf_pymunk run|validate ...`: bad input is one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


from fepf_pymunk.errors import EXIT_BAD_INPUT, InputError, guarded


MAX_SEED = 2 ** 63 - 1


def _seed(value: int, source: str, flag: str = "--seed") -> int:
    if not 0 <= value <= MAX_SEED:
        raise InputError(source, flag, f"must be a whole number from 0 to 2**63 - 1, got {value}")
    return value


def comma_list(spec: str) -> list[str]:
    """The items of a comma-separated option, blanks dropped (the one parser of such lists)."""
    return [item.strip() for item in spec.split(",") if item.strip()]


def _controller_names(spec: str, source: str, flag: str, shield: str | None = None) -> list[str]:
    """Comma-separated controller names, every one checked before anything flies (a name
    may end in ``+shield``: with the safety filter). ``shield``: "on" flies every one with
    the filter, "both" each without and then with it (side by side in a report)."""
    from fepf_pymunk.controllers import CONTROLLERS
    from fepf_pymunk.shield import SUFFIX
    names = comma_list(spec)
    if not names:
        raise InputError(source, flag, "needs at least one controller name")
    unknown = [c for c in names if c.removesuffix(SUFFIX) not in CONTROLLERS]
    if unknown:
        raise InputError(source, flag, f"unknown controller {unknown[0]!r} (choose from {', '.join(CONTROLLERS)}; "
                                       f"any of them{SUFFIX} with the safety filter)")
    if shield == "on":
        names = [c if c.endswith(SUFFIX) else c + SUFFIX for c in names]
    elif shield == "both":
        names = [v for c in names for v in (c.removesuffix(SUFFIX), c.removesuffix(SUFFIX) + SUFFIX)]
    return list(dict.fromkeys(names))


def _workers(value: int | None, source: str) -> int | None:
    if value is not None and value < 1:
        raise InputError(source, "--workers", f"must be at least 1 (leave it out for one per core), got {value}")
    return value


def _mapper(workers: int | None, dask_scheduler: str | None, source: str):
    """The pluggable map (fepf_pymunk.executors) for compare, contacts and the GA: a
    cluster that cannot be reached is one line, like any bad input."""
    from fepf_pymunk.executors import make_map
    _workers(workers, source)
    try:
        return make_map(workers, dask_scheduler)
    except (RuntimeError, OSError, TimeoutError) as exc:
        raise InputError(dask_scheduler or source, "--dask-scheduler", str(exc) or type(exc).__name__) from None


def _cmd_validate(args) -> int:
    from fepf_pymunk.limits import check_budget
    from fepf_pymunk.world import load_world
    bad = 0
    for path in args.files:
        try:
            world = load_world(path)
            check_budget(world)
        except InputError as exc:
            print(exc, file=sys.stderr)
            bad += 1
            continue
        print(f"{path}: ok ({len(world.uavs)} UAVs, {len(world.obstacles)} obstacles)")
    return EXIT_BAD_INPUT if bad else 0


def add_disturbance_options(p: argparse.ArgumentParser) -> None:
    """Overrides of a world's [wind] and [sensing] (docs/robustness.md), for quick sweeps."""
    g = p.add_argument_group("disturbances (override the world's [wind] and [sensing]; drawn from --seed)")
    g.add_argument("--wind", metavar="VX,VY", help="steady wind [m/s]")
    g.add_argument("--turbulence", metavar="LEVEL", help="Dryden turbulence: light, moderate, severe, or "
                                                         "SIGMA,LENGTH [m/s, m]")
    g.add_argument("--gusts", metavar="RATE[,AMPLITUDE,LENGTH]",
                   help=f"1-cosine gusts at random times: per second [1/s], of amplitude [m/s] and length [m] "
                        f"(default {GUST_AMPLITUDE_MPS:g} m/s, {GUST_LENGTH_M:g} m)")
    g.add_argument("--noise", metavar="POS,VEL", help="state-estimate noise: standard deviations [m, m/s]")
    g.add_argument("--sensing-range", type=float, metavar="METRES", help="other UAVs beyond this are not seen")
    g.add_argument("--delay", type=int, metavar="STEPS", help="observations are this many control steps old")


GUST_AMPLITUDE_MPS = 8.0   # [m/s] --gusts' default amplitude
GUST_LENGTH_M = 60.0       # [m] --gusts' default length


def _floats(spec: str, n: tuple[int, ...], source: str, flag: str, what: str) -> list[float]:
    items = comma_list(spec)
    try:
        values = [float(v) for v in items]
    except ValueError:
        values = []
    if len(values) not in n or not all(math.isfinite(v) for v in values):
        raise InputError(source, flag, f"expected {what}, got {spec!r}")
    return values


def with_disturbance(world, args, source: str):
    """The world with the command line's disturbance overrides (each checked like the file's)."""
    from dataclasses import replace

    from fepf_pymunk import disturbance as d
    if all(getattr(args, k) is None for k in ("wind", "turbulence", "gusts", "noise", "sensing_range", "delay")):
        return world  # the world's own sections, already checked
    wind, sensing = world.disturbance.wind, world.disturbance.sensing
    if args.wind is not None:
        vx, vy = _floats(args.wind, (2,), source, "--wind", "VX,VY in m/s")
        if max(abs(vx), abs(vy)) > d.MAX_WIND_MPS:
            raise InputError(source, "--wind", f"components must be within +-{d.MAX_WIND_MPS:g} m/s, got {args.wind}")
        wind = replace(wind, velocity=(vx, vy))
    if args.turbulence is not None:
        if args.turbulence in d.W20_KNOTS:
            turb = d.Turbulence.named(args.turbulence)
        else:
            sigma, length = _floats(args.turbulence, (2,), source, "--turbulence",
                                    f"one of {', '.join(d.W20_KNOTS)} or SIGMA,LENGTH")
            if not (0 <= sigma <= d.MAX_WIND_MPS and length > 0):
                raise InputError(source, "--turbulence", f"needs 0 <= SIGMA <= {d.MAX_WIND_MPS:g} m/s and LENGTH > 0 m, "
                                                         f"got {args.turbulence}")
            turb = d.Turbulence(sigma + 0.0, length)  # -0.0 is 0
        wind = replace(wind, turbulence=turb)
    if args.gusts is not None:
        v = _floats(args.gusts, (1, 3), source, "--gusts", "RATE or RATE,AMPLITUDE,LENGTH")
        rate, amp, length = (v + [GUST_AMPLITUDE_MPS, GUST_LENGTH_M])[:3]
        if not (0 <= rate <= d.MAX_GUST_RATE_PER_S and 0 <= amp <= d.MAX_WIND_MPS and length > 0):
            raise InputError(source, "--gusts", f"needs 0 <= RATE <= {d.MAX_GUST_RATE_PER_S:g} /s, 0 <= AMPLITUDE <= "
                                                f"{d.MAX_WIND_MPS:g} m/s, LENGTH > 0 m, got {args.gusts}")
        wind = replace(wind, random_gusts=d.RandomGusts(rate, amp, length))
    if args.noise is not None:
        pos, vel = _floats(args.noise, (2,), source, "--noise", "POS,VEL standard deviations in m and m/s")
        if not (0 <= pos <= d.MAX_NOISE and 0 <= vel <= d.MAX_NOISE):
            raise InputError(source, "--noise", f"standard deviations must be 0 to {d.MAX_NOISE:g}, got {args.noise}")
        sensing = replace(sensing, position_noise=pos, velocity_noise=vel)
    if args.sensing_range is not None:
        if not (math.isfinite(args.sensing_range) and args.sensing_range > 0):
            raise InputError(source, "--sensing-range", f"must be > 0 m, got {args.sensing_range}")
        sensing = replace(sensing, range=args.sensing_range)
    if args.delay is not None:
        if not 0 <= args.delay <= d.MAX_DELAY_STEPS:
            raise InputError(source, "--delay", f"must be 0 to {d.MAX_DELAY_STEPS} control steps, got {args.delay}")
        sensing = replace(sensing, delay_steps=args.delay)
    # the file's drag, now that the air moves, and the random gusts' budget
    d.check_wind(wind, world.dt, world.max_time, world.source,
                 gusts_field="--gusts" if args.gusts is not None else "wind.random_gusts.rate_per_s")
    return replace(world, disturbance=d.Disturbance(wind, sensing))


def add_reading_options(p: argparse.ArgumentParser) -> None:
    """How the controllers read the world, over its [world] keys (docs/model.md, "Clutter")."""
    from fepf_pymunk.world import BLOCKINGS, ROUTES, STEERINGS
    g = p.add_argument_group("clutter (override the world's route, steering and blocking keys)")
    g.add_argument("--route", choices=ROUTES, help="none: straight at the goal (the paper); auto: a shortest route "
                                                   "for every UAV (its steering and blocking defaults follow)")
    g.add_argument("--steering", choices=STEERINGS, help="concave obstacles as their hull (the paper) or convex pieces")
    g.add_argument("--blocking", choices=BLOCKINGS, help="symmetric blocking as the paper, or never closing a passage")


def with_reading(world, args):
    """The world read as the command line asks (``WorldSpec.read_as``)."""
    return world.read_as(route=args.route, steering=args.steering, blocking=args.blocking)


def build_controller(name, world, params=None):
    """A controller by name; a bad name is bad input like a bad file."""
    from fepf_pymunk.controllers import make_controller
    try:
        return make_controller(name, world, params=params)
    except ValueError as exc:
        raise InputError(world.source, "--controller", str(exc)) from None


def _cmd_run(args) -> int:
    from fepf_pymunk import atomic
    from fepf_pymunk.metrics import summarize, table
    from fepf_pymunk.simulation import fly
    from fepf_pymunk.world import load_world

    from fepf_pymunk.limits import Budget

    for target, flag, suffixes in ((args.json, "--json", ()), (args.plot, "--plot", (".png",)),
                                   (args.video, "--video", (".mp4",))):
        atomic.check_target(target, flag, suffixes=suffixes)
    world = with_reading(with_disturbance(load_world(args.world), args, args.world), args)
    _seed(args.seed, args.world)
    if args.record_every < 1:
        raise InputError(args.world, "--record-every", f"must be a whole number of steps >= 1, got {args.record_every}")
    flag = "--compare" if args.compare is not None else "--controller"
    names = _controller_names(args.compare if args.compare is not None else args.controller, args.world, flag,
                              "on" if args.shield else None)
    from fepf_pymunk.shield import SUFFIX
    tunable = ("fepf", "fepf" + SUFFIX)   # the FEPF a parameter file sets, with or without the filter
    if args.params is not None and not set(tunable) & set(names):
        raise InputError(args.params, "--params", f"a parameter file sets the tunable FEPF: it applies to "
                                                  f"--controller fepf only, not {', '.join(names)}")
    if args.follow is not None and not (args.video or args.snapshot or args.plot):
        raise InputError(args.world, "--follow", "follows a UAV in the picture: give --video, --snapshot or --plot too")
    if args.follow is not None and args.follow not in [u.name for u in world.uavs]:
        raise InputError(world.source, "--follow", f"no UAV named {args.follow!r} (choose from "
                                                    f"{', '.join(u.name for u in world.uavs)})")
    if args.zoom is not None and not args.snapshot:
        raise InputError(args.world, "--zoom", "sets the --snapshot's view: give --snapshot too")
    if args.params is not None:
        from fepf_pymunk.params import load_params
        load_params(args.params)  # a bad file is refused before anything flies
    budget = Budget.lifted() if args.lift_limits else Budget()
    from fepf_pymunk.limits import check_budget
    check_budget(world, record_every=args.record_every, budget=budget)
    video = _video_settings(args, world)
    snapshot_path, snapshot_t = _snapshot(args, world)
    flights: list = []
    summaries: list[dict] = []
    explaining = None
    for name in names:
        controller = build_controller(name, world, args.params if name in tunable else None)
        watch = None
        if args.explain and not flights:
            from fepf_pymunk.explain import explain_request
            watch = explaining = explain_request(controller, world, args.explain)
        elif (video is not None or args.snapshot) and not flights:  # the pictures show the first flight
            from fepf_pymunk.simulation import Watch
            follow = [u.name for u in world.uavs].index(args.follow) if args.follow is not None else None
            watch = Watch(follow=follow, start=0.0 if video is not None else snapshot_t)
        flight = fly(world, controller, seed=args.seed, record_every=args.record_every, budget=budget,
                     progress=not args.quiet, watch=watch)
        flights.append(flight)
        summaries.append(summarize(flight))
        print(table(summaries[-1]))
        if len(names) > 1:
            print()
    if explaining is not None:
        from fepf_pymunk.explain import format_explanation
        rules = next((d.rules for d in flights[0].decisions.values() if d.rules is not None), None)
        print()
        print(format_explanation(rules, world) if rules else
              f"--explain: the run ended before t = {explaining.start:g} s or the UAV had parked")
    if args.json:
        payload = summaries[0] if len(summaries) == 1 else {"world": world.name, "runs": summaries}
        atomic.write_text(args.json, json.dumps(payload, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.plot:
        from fepf_pymunk.plots import plot_trajectories
        follow = [u.name for u in world.uavs].index(args.follow) if args.follow is not None else None
        plot_trajectories(flights, args.plot, follow=follow)
        print(f"wrote {args.plot}")
    if args.snapshot:
        from fepf_pymunk.render.video import VideoSettings, render_snapshot
        render_snapshot(flights[0], snapshot_path, snapshot_t, VideoSettings(width=args.width, follow=args.follow),
                        zoom_m=args.zoom)
        print(f"wrote {snapshot_path} (t = {snapshot_t:g} s)")
    if video is not None:
        from fepf_pymunk.render.video import render_video
        frames = render_video(flights[0], args.video, video)
        print(f"wrote {args.video} ({frames} frames, {video.width} px wide, {video.fps} fps, x{video.speedup:g})")
    return 0


def _snapshot(args, world):
    """--snapshot FILE.png@SECONDS, checked before flying."""
    if not args.snapshot:
        return None, None
    path, sep, when = args.snapshot.rpartition("@")
    if not sep or Path(path).suffix.lower() != ".png":
        raise InputError(args.snapshot, "--snapshot", "expected FILE.png@SECONDS")
    from fepf_pymunk import atomic
    atomic.check_target(path, "--snapshot", suffixes=(".png",))
    from fepf_pymunk.explain import moment
    t = moment(when, world, args.snapshot, "--snapshot")
    if args.zoom is not None and not args.zoom > 0:
        raise InputError(args.snapshot, "--zoom", f"must be > 0 m, got {args.zoom}")
    if args.follow is not None and args.follow not in [u.name for u in world.uavs]:
        raise InputError(world.source, "--follow", f"no UAV named {args.follow!r}")
    return path, t


def _video_settings(args, world):
    """Check every video option before flying, so bad input never costs a flight."""
    if args.video is None:
        return None
    from fepf_pymunk.render.video import VideoSettings
    if Path(args.video).suffix.lower() != ".mp4":
        raise InputError(args.video, "--video", "the video is H.264 MP4: name it *.mp4")
    if args.follow is not None and args.follow not in [u.name for u in world.uavs]:
        raise InputError(world.source, "--follow", f"no UAV named {args.follow!r} (choose from "
                                                    f"{', '.join(u.name for u in world.uavs)})")
    from fepf_pymunk.render.video import MAX_FRAMES
    try:
        settings = VideoSettings(width=args.width, fps=args.fps, speedup=args.speedup, follow=args.follow,
                                 progress=not args.quiet)
    except ValueError as exc:
        flag = next((f for f in ("width", "fps", "speed") if str(exc).startswith(f)), "video")
        raise InputError(args.video, {"speed": "--speedup"}.get(flag, f"--{flag}"), str(exc)) from None
    frames = settings.frames_for(world.max_time)
    if frames > MAX_FRAMES:
        raise InputError(args.video, "--speedup", f"a flight of up to max_time = {world.max_time:g} s at x{args.speedup:g} "
                                                  f"and {args.fps} fps is {frames:,} frames, more than the "
                                                  f"{MAX_FRAMES:,} allowed (render.video.MAX_FRAMES): raise --speedup")
    return settings


def _cmd_explain(args) -> int:
    from fepf_pymunk.explain import describe
    from fepf_pymunk import atomic
    from fepf_pymunk.params import load_params
    atomic.check_target(args.plot, "--plot", suffixes=(".png",))
    params = load_params(args.params)
    print(describe(params))
    if args.plot:
        from fepf_pymunk.plots import plot_memberships
        plot_memberships(params.genome, args.plot, title=f"FEPF membership functions ({Path(params.source).name})",
                         repulsive_max=params.design.repulsive_max)
        print(f"wrote {args.plot}")
    return 0


def _cmd_matrix(args) -> int:
    from fepf_pymunk import atomic
    from fepf_pymunk.matrix import fly_matrix, markdown
    from fepf_pymunk.world import load_world
    atomic.check_target(args.out, "--out")
    worlds = [load_world(p) for p in args.worlds]
    names = _controller_names(args.controllers, args.worlds[0], "--controllers")
    rows = fly_matrix(worlds, names)
    command = "python -m fepf_pymunk matrix " + " ".join(
        [*args.worlds, "--controllers", args.controllers, "--title", repr(args.title)] + (["--out", args.out] if args.out else []))
    text = markdown(rows, names, args.title, command)
    if args.out:
        atomic.write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def _cmd_generate(args) -> int:
    from fepf_pymunk import atomic
    import dataclasses
    if args.layout is not None:
        return _generate_layout(args)
    for flag in ("size", "cell", "density", "radius", "speed"):
        if getattr(args, flag) is not None:
            raise InputError(args.out, f"--{flag}", "shapes a generated clutter layout: give --layout too")

    from fepf_pymunk.generator import GeneratorSettings, generate, paper_obstacles
    from fepf_pymunk.world import parse_world
    from fepf_pymunk.worldfile import format_world
    import tomllib
    atomic.check_target(args.out, "--out", suffixes=(".toml",))
    _seed(args.seed, args.out)
    for flag, value, least in (("--uavs", args.uavs, 1), ("--obstacles", args.obstacles, 0)):
        if value is not None and value < least:
            raise InputError(args.out, flag, f"must be at least {least}, got {value}")
    if args.obstacles is None:
        args.obstacles = paper_obstacles(args.uavs)
    settings = dataclasses.replace(GeneratorSettings.paper_density(args.uavs), concave=args.concave)
    try:
        world = generate(args.uavs, args.seed, args.obstacles, settings=settings)
    except ValueError as exc:
        raise InputError(args.out, "--uavs/--obstacles", str(exc)) from None
    header = (f"Random world: python -m fepf_pymunk generate --uavs {args.uavs} --seed {args.seed} "
              f"--obstacles {args.obstacles}" + (" --concave" if args.concave else "")
              + "\nStarts in a band along one edge, goals on the opposite side; "
              + ("no GNRON or symmetric-blocking traps; concave U and L obstacles among the convex ones."
                 if args.concave else "no local-minimum or GNRON traps (Sec. 4.1.2)."))
    text = format_world(world, header)
    parse_world(tomllib.loads(text), args.out)  # what is written must load
    atomic.write_text(args.out, text)
    print(f"wrote {args.out} ({args.uavs} UAVs, {args.obstacles} obstacles)")
    return 0


def _generate_layout(args) -> int:
    """generate --layout: rooms, mazes, city blocks, warehouses, forests, random cells (clutter.py)."""
    from fepf_pymunk import atomic
    from fepf_pymunk.clutter import LAYOUTS, Layout, generate_layout
    atomic.check_target(args.out, "--out", suffixes=(".toml",))
    _seed(args.seed, args.out)
    if args.layout not in LAYOUTS:
        raise InputError(args.out, "--layout", f"must be one of {', '.join(LAYOUTS)}, got {args.layout!r}")
    if args.obstacles is not None or args.concave:
        raise InputError(args.out, "--obstacles" if args.obstacles is not None else "--concave",
                         "shapes the paper's random world, not a clutter --layout")
    width, height = _size(args.size or "32,32", args.out)
    cell, radius, speed = _cell_radius_speed(args, args.out)
    if args.density is not None and not (math.isfinite(args.density) and 0 <= args.density <= 1):
        raise InputError(args.out, "--density", f"must be between 0 and 1, got {args.density}")
    if args.uavs < 1:
        raise InputError(args.out, "--uavs", f"must be at least 1, got {args.uavs}")
    layout = Layout(args.layout, width, height, cell, args.density, args.uavs, radius, speed)
    try:
        world, text = generate_layout(layout, args.seed)
    except ValueError as exc:
        raise InputError(args.out, "--uavs", str(exc)) from None
    atomic.write_text(args.out, text)
    print(f"wrote {args.out} ({args.layout}, {width} x {height} cells of {cell:g} m, {len(world.uavs)} UAVs, "
          f"{len(world.file_obstacles)} obstacles)")
    return 0


MAX_MAP_SIDE = 4096  # cells: the largest generated or imported map side


def _size(spec: str, source: str) -> tuple[int, int]:
    parts = comma_list(spec)
    try:
        w, h = (int(v) for v in parts)
    except ValueError:
        raise InputError(source, "--size", f"must be WIDTH,HEIGHT in cells, got {spec!r}") from None
    if not (4 <= w <= MAX_MAP_SIDE and 4 <= h <= MAX_MAP_SIDE):
        raise InputError(source, "--size", f"each side must be 4 to {MAX_MAP_SIDE} cells, got {spec!r}")
    return w, h


def _cell_radius_speed(args, source: str) -> tuple[float, float, float]:
    """--cell, --radius and --speed of a grid world, each checked, and a UAV that fits a cell."""
    from fepf_pymunk.gridmap import DEFAULT_CELL_M, DEFAULT_RADIUS_M, DEFAULT_SPEED_MPS
    cell = _positive(args.cell, DEFAULT_CELL_M, source, "--cell")
    radius = _positive(args.radius, DEFAULT_RADIUS_M, source, "--radius")
    speed = _positive(args.speed, DEFAULT_SPEED_MPS, source, "--speed")
    if not 2 * radius < cell:
        raise InputError(source, "--radius", f"a UAV ({radius:g} m) must fit in a cell ({cell:g} m) with room "
                                             f"to spare: needs 2 x radius < cell")
    return cell, radius, speed


def _positive(value: float | None, default: float, source: str, flag: str) -> float:
    if value is None:
        return default
    if not (math.isfinite(value) and 0 < value <= 1e4):
        raise InputError(source, flag, f"must be a number > 0 (and at most 10000), got {value}")
    return float(value)


def _cmd_import_map(args) -> int:
    """import-map: a MovingAI .map (and .scen) as a world file (gridmap.py)."""
    import numpy as np

    from fepf_pymunk import atomic
    from fepf_pymunk.gridmap import DEFAULT_RADIUS_M, DEFAULT_SPEED_MPS, grid_world, random_agents, read_map, read_scen
    atomic.check_target(args.out, "--out", suffixes=(".toml",))
    _seed(args.seed, args.map)
    cell, radius, speed = _cell_radius_speed(args, args.map)
    if args.agents is not None and args.agents < 1:
        raise InputError(args.map, "--agents", f"must be at least 1, got {args.agents}")
    grid = read_map(args.map)
    if args.scen is not None:
        agents = read_scen(args.scen, grid, args.agents)
        origin = f"the first {len(agents)} agents of {Path(args.scen).name}"
    else:
        agents = random_agents(grid, args.agents if args.agents is not None else 10, np.random.default_rng(args.seed),
                               source=args.map)
        origin = f"{len(agents)} agents on random free cells (seed {args.seed})"
    command = " ".join(["python -m fepf_pymunk import-map", args.map] + (["--scen", args.scen] if args.scen else [])
                       + (["--agents", str(args.agents)] if args.agents is not None else [])
                       + ["--cell", f"{cell:g}"] + ([] if args.scen else ["--seed", str(args.seed)])
                       + (["--radius", f"{radius:g}"] if radius != DEFAULT_RADIUS_M else [])
                       + (["--speed", f"{speed:g}"] if speed != DEFAULT_SPEED_MPS else []) + ["-o", args.out])
    header = f"Imported grid map: {command}\n{grid.width} x {grid.height} cells of {cell:g} m; {origin}."
    world, text = grid_world(grid, agents, cell, radius, speed, header=header)
    atomic.write_text(args.out, text)
    print(f"wrote {args.out} ({grid.width} x {grid.height} cells, {len(world.file_obstacles)} polygons, "
          f"{len(world.uavs)} UAVs)")
    return 0


def _cmd_picture(args) -> int:
    from fepf_pymunk import atomic
    from fepf_pymunk.plots import plot_world
    from fepf_pymunk.world import load_world
    atomic.check_target(args.out, "--out", suffixes=(".png",))
    plot_world(load_world(args.world), args.out)
    print(f"wrote {args.out}")
    return 0


def _cmd_compare(args) -> int:
    from fepf_pymunk import atomic
    from fepf_pymunk.compare import PAPER, run_compare
    from fepf_pymunk.metrics import summarize
    from fepf_pymunk.paperworlds import shapes_world
    from fepf_pymunk.report import write_report
    from fepf_pymunk.simulation import fly
    atomic.check_target(args.out, "--out", folder=True)
    _workers(args.workers, args.out)
    _seed(args.seed, args.out)
    if args.paper:
        controllers, uavs, cases, seed = list(PAPER.controllers), list(PAPER.uavs), PAPER.cases, PAPER.seed
    else:
        controllers = comma_list(args.controllers)
        try:
            uavs = [int(n) for n in comma_list(args.uavs)]
        except ValueError:
            raise InputError(args.out, "--uavs", f"must be comma-separated whole numbers, got {args.uavs!r}") from None
        cases, seed = args.cases, args.seed
    if not uavs or min(uavs) < 1:
        raise InputError(args.out, "--uavs", f"needs UAV counts of at least 1, got {args.uavs!r}")
    if cases < 1:
        raise InputError(args.out, "--cases", f"must be at least 1, got {cases}")
    controllers = _controller_names(",".join(controllers), args.out, "--controllers", "both" if args.shield else None)
    out = Path(args.out)
    if args.worlds is not None:
        return _compare_worlds(args, controllers, out)
    if args.routes is not None:
        raise InputError(args.out, "--routes", "flies the worlds of --worlds routed and not: give --worlds DIR")
    if args.disturbance is not None:
        return _sweep(args, controllers, uavs, cases, seed, out)
    mapper = _mapper(args.workers, args.dask_scheduler, args.out)
    try:
        rows = run_compare(controllers, uavs, cases, seed, out, mapper, progress=not args.quiet)
    finally:
        mapper.close()
    world = shapes_world()
    shapes = {c: summarize(fly(world, build_controller(c, world))) for c in controllers}
    command = ("python -m fepf_pymunk compare --paper" if args.paper else
               f"python -m fepf_pymunk compare --controllers {','.join(controllers)} --uavs "
               f"{','.join(map(str, uavs))} --cases {cases} --seed {seed}") + f" --out {args.out}"
    write_report(rows, controllers, out, shapes, command)
    print(f"wrote {out / 'cases.csv'} ({len(rows)} flights) and {out / 'report.md'}")
    return 0


def _compare_worlds(args, controllers, out) -> int:
    """compare --worlds DIR: every world of a folder, every controller, routed and not (worldset.py)."""
    from fepf_pymunk.worldset import ROUTES, run_worlds, world_files, write_report
    if args.paper or args.disturbance is not None:
        raise InputError(args.out, "--paper" if args.paper else "--disturbance",
                         "compares the paper's random cases; --worlds flies a folder of world files instead")
    routes = comma_list(args.routes or ",".join(ROUTES))
    bad = [r for r in routes if r not in ROUTES]
    if not routes or bad:
        raise InputError(args.out, "--routes", f"routes are {', '.join(ROUTES)}, got {args.routes!r}")
    files = world_files(args.worlds)
    from fepf_pymunk.world import load_world
    for f in files:   # every file is checked before anything flies
        load_world(f)
    mapper = _mapper(args.workers, args.dask_scheduler, args.out)
    try:
        flights, bounds = run_worlds(files, controllers, routes, out, mapper, progress=not args.quiet)
    finally:
        mapper.close()
    command = (f"python -m fepf_pymunk compare --worlds {args.worlds} --controllers {','.join(controllers)} "
               f"--routes {','.join(routes)} --out {args.out}")
    write_report(flights, bounds, controllers, routes, out, command)
    print(f"wrote {out / 'flights.csv'} ({len(flights)} flights), {out / 'worlds.csv'} and {out / 'report.md'}")
    return 0


def _sweep(args, controllers, uavs, cases, seed, out) -> int:
    """compare --disturbance: the robustness sweep (fepf_pymunk/robustness.py)."""
    from fepf_pymunk.disturbance import LEVELS
    from fepf_pymunk.robustness import CSV_NAME, run_sweep, write_report
    levels = comma_list(args.disturbance)
    bad = [lv for lv in levels if lv not in LEVELS]
    if not levels or bad:
        raise InputError(args.out, "--disturbance", f"levels are {', '.join(LEVELS)}, got {args.disturbance!r}")
    if args.paper:
        raise InputError(args.out, "--disturbance", "the paper's protocol is calm: give --controllers, --uavs, "
                                                    "--cases instead of --paper")
    mapper = _mapper(args.workers, args.dask_scheduler, args.out)
    try:
        rows = run_sweep(levels, controllers, uavs, cases, seed, out, mapper, progress=not args.quiet)
    finally:
        mapper.close()
    command = (f"python -m fepf_pymunk compare --disturbance {','.join(levels)} --controllers {','.join(controllers)} "
               f"--uavs {','.join(map(str, uavs))} --cases {cases} --seed {seed} --out {args.out}")
    write_report(rows, levels, controllers, out, command)
    print(f"wrote {out / CSV_NAME} ({len(rows)} flights) and {out / 'robustness.md'}")
    return 0


def _cmd_contacts(args) -> int:
    from fepf_pymunk import atomic
    from fepf_pymunk.compare import case_path, read_rows
    from fepf_pymunk.safety import fly_case_contacts, summary, write_rows
    atomic.check_target(args.out, "--out", suffixes=(".csv",))
    _workers(args.workers, args.out)
    folder = Path(args.folder)
    csv_path = folder / "cases.csv"
    if not csv_path.is_file():
        raise InputError(str(csv_path), "cases.csv", "no comparison here: run `compare --out` into this folder first")
    wanted = _controller_names(args.controllers, str(csv_path), "--controllers")
    rows = [r for r in read_rows(csv_path) if r["controller"] in wanted and r["contacts"] > 0]
    tasks = [(r["controller"], r["uavs"], r["case"], str(case_path(folder, r["uavs"], r["case"]))) for r in rows]
    mapper = _mapper(args.workers, None, args.out)
    try:
        found = [row for batch in mapper(fly_case_contacts, tasks) for row in batch]
    finally:
        mapper.close()
    write_rows(Path(args.out), found)
    print(summary(found))
    print(f"wrote {args.out} ({len(found)} contacts in {len(tasks)} flights)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m fepf_pymunk",
                                     description="Fly, check and measure UAV collision-avoidance worlds.")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a world file and print its metrics")
    run.add_argument("world", help="world file (TOML)")
    run.add_argument("--controller", default="direct", help="controller name (default: direct)")
    run.add_argument("--params", help="controller parameter file (TOML)")
    run.add_argument("--shield", action="store_true",
                     help="fly with the safety filter between the controller and the actuators (docs/safety.md); "
                          "the same as naming the controller NAME+shield")
    run.add_argument("--json", metavar="OUT.json", help="write the run summary as JSON")
    run.add_argument("--seed", type=int, default=0,
                     help="seed of the run's random draws: wind, gusts, sensing noise (default: 0)")
    run.add_argument("--compare", metavar="C1,C2,...",
                     help="fly several controllers on the same world (one table each, overlaid in --plot)")
    run.add_argument("--plot", metavar="FILE.png", help="draw the trajectories (Figs. 7, 9, 10)")
    run.add_argument("--video", metavar="FILE.mp4", help="render an H.264 MP4 of the (first) flight")
    run.add_argument("--width", type=int, default=960, help="video width in pixels (default 960)")
    run.add_argument("--fps", type=int, default=30, help="video frames per second (default 30)")
    run.add_argument("--speedup", type=float, default=4.0,
                     help="simulated seconds per second of video (default 4)")
    run.add_argument("--follow", metavar="UAV", help="in the video, follow one UAV and show its firing rules")
    run.add_argument("--snapshot", metavar="FILE.png@SECONDS", help="write the video's frame at that time as a PNG")
    run.add_argument("--zoom", type=float, metavar="METRES",
                     help="with --snapshot: a square view this far either side of the --follow UAV")
    run.add_argument("--record-every", type=int, default=1, metavar="K",
                     help="keep every K-th state of the trajectory (plots, video); the metrics are measured at "
                          "every step whatever K is (default 1: every state)")
    run.add_argument("--quiet", action="store_true", help="no progress bar (there is none when stderr is not a terminal)")
    run.add_argument("--lift-limits", action="store_true",
                     help="fly even past the control-step, substep and recording limits (fepf_pymunk/limits.py)")
    run.add_argument("--explain", metavar="UAV@SECONDS",
                     help="print the firing strength of every rule for one UAV at one moment (fuzzy controllers)")
    add_disturbance_options(run)
    add_reading_options(run)
    run.set_defaults(func=_cmd_run)

    exp = sub.add_parser("explain", help="print the FEPF rule tables as sentences and its membership functions")
    exp.add_argument("params", nargs="?", help="parameter file (default: the shipped default)")
    exp.add_argument("--plot", metavar="FILE.png", help="also draw every membership function")
    exp.set_defaults(func=_cmd_explain)

    mat = sub.add_parser("matrix", help="fly worlds with several controllers and tabulate who arrives")
    mat.add_argument("worlds", nargs="+", metavar="WORLD")
    mat.add_argument("--controllers", default="apf,epf,fepf")
    mat.add_argument("--title", default="Which controller reaches which case")
    mat.add_argument("--out", metavar="FILE.md")
    mat.set_defaults(func=_cmd_matrix)

    gen = sub.add_parser("generate", help="write a random Monte Carlo world file (Sec. 4.1.2) at the paper's density "
                                          "(the region grows with sqrt(N) beyond 14 UAVs)")
    gen.add_argument("--uavs", type=int, required=True)
    gen.add_argument("--seed", type=int, required=True)
    gen.add_argument("--obstacles", type=int, default=None,
                     help="obstacles (default: the paper's density, 6 per 14 UAVs, at least 6)")
    gen.add_argument("--concave", action="store_true",
                     help="also U- and L-shaped (concave) obstacles: not the paper's protocol, for training")
    gen.add_argument("--layout", metavar="KIND",
                     help="a cluttered world instead: rooms, maze, city, warehouse, forest or cells (docs/clutter.md)")
    gen.add_argument("--size", metavar="W,H", help="with --layout: the map in cells (default 32,32)")
    gen.add_argument("--cell", type=float, metavar="METRES", help="with --layout: a cell's side (default 5)")
    gen.add_argument("--density", type=float, metavar="SHARE",
                     help="with --layout: 0 to 1, what it means per layout (docs/clutter.md)")
    gen.add_argument("--radius", type=float, metavar="METRES", help="with --layout: the UAVs' radius (default 0.5)")
    gen.add_argument("--speed", type=float, metavar="M/S", help="with --layout: the UAVs' speed limit (default 7)")
    gen.add_argument("-o", "--out", required=True, metavar="FILE.toml")
    gen.set_defaults(func=_cmd_generate)

    imp = sub.add_parser("import-map", help="a MovingAI grid map (.map, and .scen agents) as a routed world file")
    imp.add_argument("map", metavar="FILE.map")
    imp.add_argument("--scen", metavar="FILE.scen", help="agents from the scenario's first lines (else random cells)")
    imp.add_argument("--agents", type=int, help="how many agents (default: every scenario line, or 10 random)")
    imp.add_argument("--cell", type=float, metavar="METRES", help="a cell's side (default 5)")
    imp.add_argument("--seed", type=int, default=0, help="seed of the random agents (default 0)")
    imp.add_argument("--radius", type=float, metavar="METRES", help="the UAVs' radius (default 0.5)")
    imp.add_argument("--speed", type=float, metavar="M/S", help="the UAVs' speed limit (default 7)")
    imp.add_argument("-o", "--out", required=True, metavar="WORLD.toml")
    imp.set_defaults(func=_cmd_import_map)

    pic = sub.add_parser("picture", help="draw a world file (obstacles, hulls, starts, goals) as a PNG")
    pic.add_argument("world")
    pic.add_argument("-o", "--out", required=True, metavar="FILE.png")
    pic.set_defaults(func=_cmd_picture)

    cmp_ = sub.add_parser("compare", help="fly many random cases with several controllers (Sec. 4.1.2)")
    cmp_.add_argument("--controllers", default="epf,fepf1,fepf2,apf,orca")
    cmp_.add_argument("--uavs", default="4,6,8,10,12,14", help="UAV counts, comma-separated")
    cmp_.add_argument("--cases", type=int, default=100, help="cases per UAV count")
    cmp_.add_argument("--seed", type=int, default=0)
    cmp_.add_argument("--workers", type=int, default=None, help="worker processes (default: the number of cores)")
    cmp_.add_argument("--dask-scheduler", metavar="ADDRESS", help="fly on a dask.distributed cluster")
    cmp_.add_argument("--paper", action="store_true",
                      help="exactly the paper's protocol: epf,fepf1,fepf2 x 4..14 UAVs x 100 cases, seed 0")
    cmp_.add_argument("--disturbance", metavar="LEVELS",
                      help="the robustness sweep: fly every case at each named level (calm, light, moderate, "
                           "severe; docs/robustness.md) into DIR/robustness.csv and robustness.md")
    cmp_.add_argument("--worlds", metavar="DIR", help="fly every world file of a folder instead of random cases "
                                                     "(report per layout against each world's lower bounds)")
    cmp_.add_argument("--routes", metavar="auto,none", help="with --worlds: fly routed, not routed, or both (default)")
    cmp_.add_argument("--shield", action="store_true",
                      help="fly every controller also with the safety filter (NAME+shield beside NAME; "
                           "docs/safety.md), the random cases, --paper, --disturbance and --worlds alike")
    cmp_.add_argument("--out", required=True, metavar="DIR")
    cmp_.add_argument("--quiet", action="store_true")
    cmp_.set_defaults(func=_cmd_compare)

    con = sub.add_parser("contacts", help="re-fly a comparison's flights with contacts and classify every contact")
    con.add_argument("folder", metavar="DIR", help="a compare --out folder (cases.csv and cases/)")
    con.add_argument("--controllers", default="fepf1,fepf2")
    con.add_argument("--workers", type=int, default=None)
    con.add_argument("--out", required=True, metavar="FILE.csv")
    con.set_defaults(func=_cmd_contacts)

    val = sub.add_parser("validate", help="check world files without flying them")
    val.add_argument("files", nargs="+", metavar="FILE")
    val.set_defaults(func=_cmd_validate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return guarded(lambda: args.func(args))
