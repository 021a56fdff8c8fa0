"""Control steps per second of the flight loop with `direct`, and where the time goes.

Reference, measured in the same run: every UAV of the same world a body in one pymunk
space, stepped with the same substeps and forces set before each substep (no controller,
no metrics, no Python bookkeeping: ``common.bare_pymunk``). The loop steps in pymunk only
the UAVs within contact reach of something, so the ratio can exceed 1; the ring world
crosses every UAV through the middle, so here many are.

    python bench/bench_loop.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import bare_pymunk, random_world, row  # noqa: E402

from fepf_pymunk.controllers import make_controller  # noqa: E402
from fepf_pymunk.simulation.flight import fly  # noqa: E402

STEPS = 400  # control steps per measurement (20 s of flight at dt = 0.05 s)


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
        ref = max(bare_pymunk(world, flight.steps) for _ in range(3)) / world.dt
        share = flight.clock["physics"] / flight.wall_seconds
        ctrl = flight.clock["controller"] / flight.wall_seconds
        print(row(f"direct loop, {n} UAVs + 10 obstacles", rate, "steps/s", "bare pymunk steps/s", ref))
        print(f"{'':<44} time share: pymunk and free flight {share:5.1%}, controller {ctrl:5.1%}, "
              f"loop bookkeeping & metrics {1 - share - ctrl:5.1%}; {len(flight.contacts)} contacts")


if __name__ == "__main__":
    import argparse
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
