"""FEPF control steps per second against pyrvo's C++ ORCA on the same worlds, side by side.

    python bench/bench_orca.py [--sizes 14,100,400]

Worlds from the generator at the paper's density (14 UAVs and 6 obstacles per 300 m x
300 m; the side grows with sqrt(N)). Both fly the whole world in the same loop; the
figure is the controller's own work per control step: for FEPF the controller call
(fuzzy inference, the k-d tree culling, Algorithm 1), for ORCA pyrvo's `do_step` (ORCA's
neighbour search, linear programs and integration, in C++). Physics (pymunk) is not in
FEPF's figure, the metrics in neither. Our Python preferred-velocity planning for ORCA
(visibility queries, Dijkstra around obstacles) is printed apart. Target: FEPF at least
as fast as the C++ ORCA.
"""

from __future__ import annotations

import argparse
import math
import time

from fepf_pymunk.controllers import make_controller
from fepf_pymunk.generator import GeneratorSettings, generate
from fepf_pymunk.simulation import fly

STEPS = 200


def timed_orca(world):
    """Fly with ORCA; ORCA's own work is pyrvo's do_step (C++: neighbours, linear programs,
    integration); our preferred-velocity planning around obstacles is reported apart."""
    pilot = make_controller("orca", world)
    flight = fly(world, pilot, max_time=STEPS * world.dt)
    return flight.steps / pilot.engine.orca_seconds, flight.steps / flight.clock["controller"]


def timed_plain_orca(world) -> float:
    """do_step alone for plain ORCA (straight preferred velocities), where planning is too slow."""
    from fepf_pymunk.orca import OrcaParams, OrcaPilot
    pilot = OrcaPilot(OrcaParams(plan_routes=False))
    flight = fly(world, pilot, max_time=STEPS * world.dt)
    return flight.steps / pilot.engine.orca_seconds


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="14,100,400")
    args = ap.parse_args()
    print(f"{'UAVs':>5} {'side [m]':>9} {'FEPF [steps/s]':>15} {'ORCA C++ do_step [steps/s]':>27} {'ratio':>7}"
          f"   {'ORCA waypoint planning [steps/s]':>33}")
    for n in (int(x) for x in args.sizes.split(",")):
        side = 300.0 * math.sqrt(n / 14)
        # spacing shrinks with the region's side so that 400 starts fit in the edge bands
        world = generate(n, seed=1, n_obstacles=round(6 * n / 14),
                         settings=GeneratorSettings(size=side, min_spacing=min(12.0, 4 * side / (2.5 * n))))
        flight = fly(world, make_controller("fepf", world), max_time=STEPS * world.dt)
        fepf = flight.steps / flight.clock["controller"]
        if n <= 100:
            orca, planning = timed_orca(world)
            note = f"{planning:>33.0f}"
        else:
            orca, note = timed_plain_orca(world), f"{'(plain ORCA: straight to goal)':>33}"
        print(f"{n:>5} {side:>9.0f} {fepf:>15.0f} {orca:>27.0f} {fepf / orca:>7.3f}   {note}")


if __name__ == "__main__":
    main()
