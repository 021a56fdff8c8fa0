"""Whole flights: FEPF through `fly` against pyrvo's ORCA flown from a user's Python loop,
on the same generated world files, in simulated seconds per wall second.

    python bench/bench_flight.py [--sizes 14,100,400,1000] [--repeats 3]

Worlds: `generate --uavs N --seed 1` at the paper's density (14 UAVs and 6 obstacles per
300 m x 300 m; the region grows with sqrt(N)). For each size, interleaved, best of
``--repeats``:

- FEPF: `make_controller("fepf", world)` and `fly(world, controller)`, the whole flight
  as `run` flies it: controller, pymunk, bookkeeping, separations and threshold entries.
- ORCA: pyrvo's simulator set up from the same file (agents with the UAVs' radii plus
  half of tau1 and speed limits, obstacles as hulls inflated by the other half, as
  `fepf_pymunk.controllers.orca` does), flown by a plain Python loop as a user would write it: each
  step the preferred velocities straight at the goals (numpy), `set_agent_pref_velocity`
  per agent, `do_step`, `get_agent_position` per agent, arrivals moved out of the way.
  It flies as long as the FEPF flight did (simulated), or until every agent arrived.
- The bare-pymunk floor: every UAV a body in one pymunk space with the obstacles, the
  same substeps, forces set before every substep, no Python callback, no controller, no
  bookkeeping: what stepping every body in pymunk costs. The flight loop steps in pymunk
  only the UAVs within contact reach of something (fepf_pymunk/simulation/physics.py), so it can
  beat this floor; the ratio shows by how much.

The largest size also runs the FEPF flight in a fresh process and prints its peak
memory (ru_maxrss). Targets (issue 12): at least 1x ORCA at 14 UAVs, 2x at 100, 3x at 400
and at 1,000.
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import bare_pymunk, row  # noqa: E402

TARGETS = {14: 1.0, 100: 2.0, 400: 3.0, 1000: 3.0}


def make_worlds(sizes, folder: Path) -> dict[int, Path]:
    """World files written by the command line, as a user would make them."""
    paths = {}
    for n in sizes:
        path = folder / f"bench-{n}uav.toml"
        subprocess.run([sys.executable, "-m", "fepf_pymunk", "generate", "--uavs", str(n), "--seed", "1",
                        "-o", str(path)], check=True, capture_output=True)
        paths[n] = path
    return paths


def fepf_flight(world) -> tuple[float, float, object]:
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.simulation.flight import fly
    t0 = time.perf_counter()
    flight = fly(world, make_controller("fepf", world))
    wall = time.perf_counter() - t0
    return flight.sim_time / wall, wall, flight


def orca_flight(world, sim_seconds: float) -> tuple[float, float, int]:
    """pyrvo flown by a plain user loop; returns sim-s per wall-s, wall seconds, arrivals."""
    import pyrvo

    from fepf_pymunk.controllers.orca import OrcaParams, _polygon, inflate
    p = OrcaParams(plan_routes=False)
    t0 = time.perf_counter()
    n = len(world.uavs)
    radii = np.array([u.radius for u in world.uavs]) + p.threshold / 2
    speeds = np.array([u.speed for u in world.uavs])
    goals = np.array([u.goal for u in world.uavs], dtype=float)
    sim = pyrvo.RVOSimulator(world.dt, p.neighbor_dist, p.max_neighbors, p.time_horizon, p.time_horizon_obst,
                             float(radii.max()), float(speeds.max()))
    for i, u in enumerate(world.uavs):
        sim.add_agent(tuple(map(float, u.start)), p.neighbor_dist, p.max_neighbors, p.time_horizon,
                      p.time_horizon_obst, float(radii[i]), float(u.speed), (0.0, 0.0))
    for o in world.obstacles:
        sim.add_obstacle([tuple(map(float, q)) for q in inflate(_polygon(o), p.threshold / 2)])
    sim.process_obstacles()
    pos = np.array([u.start for u in world.uavs], dtype=float)
    flying = np.ones(n, dtype=bool)
    steps = int(math.ceil(min(sim_seconds, world.max_time) / world.dt - 1e-9))
    step = 0
    while step < steps and flying.any():
        d = goals - pos
        dist = np.hypot(d[:, 0], d[:, 1])
        pref = (d / np.maximum(dist, 1e-9)[:, None] * np.minimum(speeds, dist / world.dt)[:, None]) * flying[:, None]
        for i, v in enumerate(pref.tolist()):
            sim.set_agent_pref_velocity(i, v)
        sim.do_step()
        pos = np.array([sim.get_agent_position(i).to_tuple() for i in range(n)])
        step += 1
        for i in np.flatnonzero(flying & (dist <= world.goal_tolerance)):  # arrived: out of the way
            flying[i] = False
            sim.set_agent_position(int(i), (-1e6 - 1e3 * i, -1e6))
            sim.set_agent_max_speed(int(i), 0.0)
    wall = time.perf_counter() - t0
    return step * world.dt / wall, wall, int((~flying).sum())


def peak_memory(path: Path) -> tuple[float, float, int]:
    """The FEPF flight of a world file in a fresh process: peak RSS [MB], wall [s], steps."""
    code = textwrap.dedent(f"""
        import resource, time
        from fepf_pymunk.controllers import make_controller
        from fepf_pymunk.simulation.flight import fly
        from fepf_pymunk.world.spec import load_world
        world = load_world({str(path)!r})
        t0 = time.perf_counter()
        flight = fly(world, make_controller("fepf", world))
        print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, time.perf_counter() - t0, flight.steps)
    """)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1]), int(out[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="14,100,400,1000")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]

    from fepf_pymunk.world.spec import load_world
    with tempfile.TemporaryDirectory() as tmp:
        paths = make_worlds(sizes, Path(tmp))
        print(f"{'figure':<44} {'value':>12} {'unit':<10} {'reference':<28} {'ref value':>12}")
        for n in sizes:
            world = load_world(paths[n])
            fepf_flight(load_world(paths[min(sizes)]))  # the compiled steps load from numba's cache once
            best_fepf = best_orca = best_bare = 0.0
            for _ in range(args.repeats):
                rate, wall, flight = fepf_flight(world)
                best_fepf = max(best_fepf, rate)
                orca_rate, orca_wall, orca_arrived = orca_flight(world, flight.sim_time)
                best_orca = max(best_orca, orca_rate)
                best_bare = max(best_bare, bare_pymunk(world, flight.steps))
            arrived = int(np.isfinite(flight.arrival_time).sum())
            print(f"-- {n} UAVs, {len(world.obstacles)} obstacles, {world.size[0]:.0f} m: FEPF {flight.steps} steps "
                  f"({flight.sim_time:.1f} s simulated, {arrived}/{n} arrived, {len(flight.contacts)} contacts, "
                  f"{wall:.2f} s wall); ORCA flew {orca_wall:.2f} s wall, {orca_arrived}/{n} arrived")
            print(row(f"FEPF flight, {n} UAVs [sim s / wall s]", best_fepf, "x realtime", "plain ORCA, Python loop",
                      best_orca) + f"   target >= {TARGETS.get(n, 1.0):g}")
            print(row(f"FEPF flight, {n} UAVs [sim s / wall s]", best_fepf, "x realtime", "bare pymunk, same substeps",
                      best_bare))
            if n == max(sizes):
                mb, wall, steps = peak_memory(paths[n])
                print(f"{'':<44} {n}-UAV flight in a fresh process: peak memory {mb:.0f} MB, {wall:.1f} s, "
                      f"{steps} steps ({steps / wall:.0f} steps/s)")
    print(f"(this process: peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB)")


if __name__ == "__main__":
    main()
