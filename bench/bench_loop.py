"""Control steps per second of the flight loop with `direct`, and where the time goes.

Reference, measured in the same run: the bare pymunk space of the same world stepped
with the same substeps and constant forces (no controller, no metrics, no Python
bookkeeping). The ratio is the loop's speed as a share of pymunk's alone.

    python bench/bench_loop.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import random_world, row  # noqa: E402

from fepf_pymunk.controllers import make_controller  # noqa: E402
from fepf_pymunk.physics import AirSpace  # noqa: E402
from fepf_pymunk.simulation import fly  # noqa: E402

STEPS = 400  # control steps per measurement (20 s of flight at dt = 0.05 s)


def bare_pymunk(world, steps: int) -> float:
    air = AirSpace(world)
    forces = np.zeros((len(world.uavs), 2))
    forces[:, 0] = 1.0
    air.step(forces, world.dt)
    h = world.dt / air.substeps
    t0 = time.perf_counter()
    for _ in range(steps * air.substeps):
        air.space.step(h)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    print(f"{'figure':<44} {'value':>12} {'unit':<10} {'reference':<28} {'ref value':>12}")
    for n in (14, 100):
        world = random_world(n, 10, seed=1, max_time=STEPS * 0.05)
        best = None
        for _ in range(3):
            flight = fly(world, make_controller("direct", world))
            rate = flight.steps / flight.wall_seconds
            if best is None or rate > best[0]:
                best = (rate, flight)
        rate, flight = best
        ref = max(bare_pymunk(world, flight.steps) for _ in range(3))
        share = flight.clock["physics"] / flight.wall_seconds
        ctrl = flight.clock["controller"] / flight.wall_seconds
        print(row(f"direct loop, {n} UAVs + 10 obstacles", rate, "steps/s", "bare pymunk steps/s", ref))
        print(f"{'':<44} time share: pymunk {share:5.1%}, controller {ctrl:5.1%}, "
              f"loop bookkeeping & metrics {1 - share - ctrl:5.1%}")


if __name__ == "__main__":
    main()
