"""FEPF control steps per second, beside the no-avoidance `direct` loop on the same world.

    python bench/bench_fepf.py

Part 1: 14 and 100 UAVs with 10 obstacles in the paper's 300 m x 300 m region.
Part 2: constant density (region side grows with sqrt(N), obstacles with N): a step's
cost per UAV should stay about flat, because the compiled step's grids only look at
pairs within reach.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import random_world, row  # noqa: E402

from fepf_pymunk.controllers import make_controller  # noqa: E402
from fepf_pymunk.simulation.flight import fly  # noqa: E402

STEPS = 300


def steps_per_second(world, name: str, repeats: int = 3):
    # a short flight first: the first call of the compiled step in a process loads it from
    # numba's cache (milliseconds), which would land in one flight's controller time
    fly(world, make_controller(name, world), max_time=5 * world.dt)
    best = None
    for _ in range(repeats):
        flight = fly(world, make_controller(name, world))
        rate = flight.steps / flight.wall_seconds
        if best is None or rate > best[0]:
            best = (rate, flight)
    return best


def main() -> None:
    print(f"{'figure':<44} {'value':>12} {'unit':<10} {'reference':<28} {'ref value':>12}")
    for n in (14, 100):
        world = random_world(n, 10, seed=1, max_time=STEPS * 0.05)
        rate, flight = steps_per_second(world, "fepf")
        ref, _ = steps_per_second(world, "direct")
        print(row(f"FEPF loop, {n} UAVs + 10 obstacles", rate, "steps/s", "direct loop steps/s", ref))
        print(f"{'':<44} controller share {flight.clock['controller'] / flight.wall_seconds:5.1%}, "
              f"{flight.clock['controller'] / flight.steps * 1e6:.1f} us per step in the controller")
    print("constant density (about 14 UAVs and 10 obstacles per 300 m x 300 m):")
    base = None
    for n in (14, 56, 224):
        side = 300.0 * math.sqrt(n / 14)
        world = random_world(n, round(10 * n / 14), seed=2, size=side, max_time=STEPS * 0.05)
        rate, flight = steps_per_second(world, "fepf", repeats=2)
        per_uav_us = flight.clock["controller"] / flight.steps / n * 1e6
        base = base or per_uav_us
        print(f"  {n:>4} UAVs in {side:5.0f} m: {rate:8.1f} steps/s, controller {per_uav_us:6.2f} us per UAV-step "
              f"(x{per_uav_us / base:4.2f} of the 14-UAV figure)")


if __name__ == "__main__":
    import argparse
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
