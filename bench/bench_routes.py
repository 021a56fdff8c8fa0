"""The route layer's cost, measured (issue 20's speed targets), whole flights as `run` flies them.

    python bench/bench_routes.py [--suite worlds/clutter] [--big 256] [--uavs 50]

1. Route share of a flight: every world of the suite flown by FEPF1 from a cold start
   (no route built yet in the process), the wall time of building the routes (graphs and
   goal trees) and following them (``Flight.clock["route"]``) beside the whole flight's.
   Target: at most 0.25 of the flight.
2. Building for a 256 x 256 map: generated city blocks and random cells (10 % blocked),
   5 m cells, ``--uavs`` UAVs: the visibility graph and every UAV's goal tree and first
   target, in a fresh process (numba's compiled code from its cache), beside the 2 s
   target.
3. ORCA with the shared route against FEPF1 on the same routed worlds (whole flights;
   target: ORCA no slower, a ratio FEPF / ORCA of at least 1).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BUILD_TARGET_S = 2.0
SHARE_TARGET = 0.25


def route_share(files: list[Path]) -> list[tuple[str, float, float]]:
    from fepf_pymunk import routes
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.simulation import fly
    from fepf_pymunk.world import load_world
    out = []
    for f in files:
        world = load_world(f)
        routes._plans.clear()   # cold: the routes are built inside this flight
        t0 = time.perf_counter()
        flight = fly(world, make_controller("fepf1", world))
        wall = time.perf_counter() - t0
        out.append((f.stem, flight.clock["route"], wall))
    return out


BUILD = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {root!r})
    from fepf_pymunk.clutter import Layout, generate_layout
    from fepf_pymunk.routes import RouteFollower, route_plan
    world, _ = generate_layout(Layout({kind!r}, {side}, {side}, density={density}, uavs={uavs}), 7)
    small, _ = generate_layout(Layout({kind!r}, 12, 12, density={density}, uavs=2), 1)
    RouteFollower(route_plan(small, 2.0), small.dt)   # loads the compiled functions (numba's cache)
    t0 = time.perf_counter()
    plan = route_plan(world, 2.0)
    follower = RouteFollower(plan, world.dt)
    took = time.perf_counter() - t0
    print(took, plan.graph(0).size, len(world.file_obstacles), sorted(set(follower.levels.tolist())))
    """)


def build_time(kind: str, side: int, density: float, uavs: int) -> tuple[float, int, int, list]:
    code = BUILD.format(root=str(ROOT), kind=kind, side=side, density=density, uavs=uavs)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split(maxsplit=3)
    return float(out[0]), int(out[1]), int(out[2]), out[3].strip()


def orca_against_fepf(files: list[Path]) -> list[tuple[str, float, float]]:
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.simulation import fly
    from fepf_pymunk.world import load_world
    out = []
    for f in files:
        world = load_world(f)
        fly(world, make_controller("fepf1", world), max_time=1.0)   # routes built, code loaded: flights alike
        times = {}
        for name in ("fepf1", "orca"):
            t0 = time.perf_counter()
            fly(world, make_controller(name, world))
            times[name] = time.perf_counter() - t0
        out.append((f.stem, times["fepf1"], times["orca"]))
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", default=str(ROOT / "worlds" / "clutter"))
    p.add_argument("--big", type=int, default=256, help="side of the big maps [cells]")
    p.add_argument("--uavs", type=int, default=50, help="UAVs on the big maps")
    p.add_argument("--orca-worlds", type=int, default=6, help="suite worlds for the ORCA comparison (one a layout)")
    args = p.parse_args()
    files = sorted(Path(args.suite).glob("*.toml"))
    print(f"1. route share of a whole FEPF1 flight, cold, {len(files)} worlds of {args.suite}")
    shares = route_share(files)
    for name, route, wall in shares:
        print(f"   {name:<16} route {route:7.3f} s  flight {wall:7.3f} s  share {route / wall:6.3f}")
    ratios = [r / w for _, r, w in shares]
    print(f"   median share {statistics.median(ratios):.3f}, largest {max(ratios):.3f} (target <= {SHARE_TARGET})")
    print(f"2. building the routes of a {args.big} x {args.big} map (5 m cells, {args.uavs} UAVs), fresh process")
    for kind, density in (("city", 0.6), ("cells", 0.1), ("maze", 0.1), ("rooms", 0.3)):
        took, corners, polys, levels = build_time(kind, args.big, density, args.uavs)
        print(f"   {kind:<8} {polys:6d} polygons {corners:7d} corners  levels {levels:<9}  built in {took:6.2f} s   "
              f"target {BUILD_TARGET_S:.1f} s   ratio {took / BUILD_TARGET_S:6.3f}")
    picks = []
    for layout in ("cells", "city", "forest", "maze", "rooms", "warehouse"):
        picks += [f for f in files if f.stem.startswith(layout)][:max(1, args.orca_worlds // 6)]
    print(f"3. ORCA with the shared route against FEPF1, whole flights, {len(picks)} worlds")
    rows = orca_against_fepf(picks)
    for name, fepf, orca in rows:
        print(f"   {name:<16} FEPF1 {fepf:7.3f} s  ORCA {orca:7.3f} s  FEPF1 / ORCA {fepf / orca:6.3f}")
    total_f, total_o = sum(r[1] for r in rows), sum(r[2] for r in rows)
    print(f"   all: FEPF1 {total_f:.2f} s, ORCA {total_o:.2f} s, FEPF1 / ORCA {total_f / total_o:.3f} (target >= 1)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
