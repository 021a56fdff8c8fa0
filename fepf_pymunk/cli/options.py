"""Options and checks several subcommands share: seeds, worker counts, controller lists, the disturbance and
reading flags."""

from __future__ import annotations

import argparse
import math

from fepf_pymunk.util.errors import InputError

MAX_SEED = 2 ** 63 - 1
DEFAULT_CONTROLLER = "fepf1"   # what `run` flies unless told: the tool's own method, the shipped GA-tuned FEPF
GUST_AMPLITUDE_MPS = 8.0   # [m/s] --gusts' default amplitude
GUST_LENGTH_M = 60.0       # [m] --gusts' default length


def check_seed(value: int, source: str, flag: str = "--seed") -> int:
    if not 0 <= value <= MAX_SEED:
        raise InputError(source, flag, f"must be a whole number from 0 to 2**63 - 1, got {value}")
    return value


def comma_list(spec: str) -> list[str]:
    """The items of a comma-separated option, blanks dropped (the one parser of such lists)."""
    return [item.strip() for item in spec.split(",") if item.strip()]


def controller_names(spec: str, source: str, flag: str, shield: str | None = None) -> list[str]:
    """Comma-separated controller names, every one checked before anything flies (a name
    may end in ``+track``: on tracked states, and ``+shield``: with the safety filter; both
    are written NAME+track+shield). ``shield``: "on" flies every one with the filter,
    "both" each without and then with it (side by side in a report)."""
    from fepf_pymunk.controllers import base_name, canonical_name, exists, known
    from fepf_pymunk.simulation.shield import SUFFIX
    from fepf_pymunk.simulation.tracking import SUFFIX as TRACK
    names = comma_list(spec)
    if not names:
        raise InputError(source, flag, "needs at least one controller name")
    # ours, navground's, or a plugin that imports (a broken one is its own one line, before anything flies)
    unknown = [c for c in names if not exists(base_name(c))]
    if unknown:
        raise InputError(source, flag, f"unknown controller {unknown[0]!r} ({known()}; any of them{TRACK} "
                                       f"on tracked states, {SUFFIX} with the safety filter)")
    names = [canonical_name(c) for c in names]
    if shield == "on":
        names = [c if c.endswith(SUFFIX) else c + SUFFIX for c in names]
    elif shield == "both":
        names = [v for c in names for v in (c.removesuffix(SUFFIX), c.removesuffix(SUFFIX) + SUFFIX)]
    return list(dict.fromkeys(names))


CONTROLLER_LIST = "{controllers}"   # in a help text: the registry's names, filled in when the help is shown


class ControllerHelp(argparse.HelpFormatter):
    """A help formatter that lists the controllers a name may be (CONTROLLER_LIST in a
    help text), looked up only when the help is shown: building the parser stays light."""

    def _expand_help(self, action: argparse.Action) -> str:
        text = super()._expand_help(action)
        if CONTROLLER_LIST not in text:
            return text
        from fepf_pymunk.controllers import CONTROLLERS
        from fepf_pymunk.controllers.plugins import registered
        names = list(CONTROLLERS) + sorted(registered())
        return text.replace(CONTROLLER_LIST, ", ".join(names))


def check_workers(value: int | None, source: str) -> int | None:
    if value is not None and value < 1:
        raise InputError(source, "--workers", f"must be at least 1 (leave it out for one per core), got {value}")
    return value


def mapper_for(workers: int | None, dask_scheduler: str | None, source: str):
    """The pluggable map (fepf_pymunk.util.executors) for compare, contacts and the GA: a
    cluster that cannot be reached is one line, like any bad input."""
    from fepf_pymunk.util.executors import make_map
    check_workers(workers, source)
    try:
        return make_map(workers, dask_scheduler)
    except (RuntimeError, OSError, TimeoutError) as exc:
        raise InputError(dask_scheduler or source, "--dask-scheduler", str(exc) or type(exc).__name__) from None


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


def floats(spec: str, n: tuple[int, ...], source: str, flag: str, what: str) -> list[float]:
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

    from fepf_pymunk.world import disturbance as d
    if all(getattr(args, k) is None for k in ("wind", "turbulence", "gusts", "noise", "sensing_range", "delay")):
        return world  # the world's own sections, already checked
    wind, sensing = world.disturbance.wind, world.disturbance.sensing
    if args.wind is not None:
        vx, vy = floats(args.wind, (2,), source, "--wind", "VX,VY in m/s")
        if max(abs(vx), abs(vy)) > d.MAX_WIND_MPS:
            raise InputError(source, "--wind", f"components must be within +-{d.MAX_WIND_MPS:g} m/s, got {args.wind}")
        wind = replace(wind, velocity=(vx, vy))
    if args.turbulence is not None:
        if args.turbulence in d.W20_KNOTS:
            turb = d.Turbulence.named(args.turbulence)
        else:
            sigma, length = floats(args.turbulence, (2,), source, "--turbulence",
                                    f"one of {', '.join(d.W20_KNOTS)} or SIGMA,LENGTH")
            if not (0 <= sigma <= d.MAX_WIND_MPS and length > 0):
                raise InputError(source, "--turbulence", f"needs 0 <= SIGMA <= {d.MAX_WIND_MPS:g} m/s and "
                                                         f"LENGTH > 0 m, got {args.turbulence}")
            turb = d.Turbulence(sigma + 0.0, length)  # -0.0 is 0
        wind = replace(wind, turbulence=turb)
    if args.gusts is not None:
        v = floats(args.gusts, (1, 3), source, "--gusts", "RATE or RATE,AMPLITUDE,LENGTH")
        rate, amp, length = (v + [GUST_AMPLITUDE_MPS, GUST_LENGTH_M])[:3]
        if not (0 <= rate <= d.MAX_GUST_RATE_PER_S and 0 <= amp <= d.MAX_WIND_MPS and length > 0):
            raise InputError(source, "--gusts", f"needs 0 <= RATE <= {d.MAX_GUST_RATE_PER_S:g} /s, 0 <= AMPLITUDE <= "
                                                f"{d.MAX_WIND_MPS:g} m/s, LENGTH > 0 m, got {args.gusts}")
        wind = replace(wind, random_gusts=d.RandomGusts(rate, amp, length))
    if args.noise is not None:
        pos, vel = floats(args.noise, (2,), source, "--noise", "POS,VEL standard deviations in m and m/s")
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
    from fepf_pymunk.world.spec import BLOCKINGS, ROUTES, STEERINGS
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
    from fepf_pymunk import make_controller
    try:
        return make_controller(name, world, params=params)
    except ValueError as exc:
        raise InputError(world.source, "--controller", str(exc)) from None


def positive(value: float | None, default: float, source: str, flag: str) -> float:
    if value is None:
        return default
    if not (math.isfinite(value) and 0 < value <= 1e4):
        raise InputError(source, flag, f"must be a number > 0 (and at most 10000), got {value}")
    return float(value)
