"""FEPF control steps per second against pyrvo's C++ ORCA on the same worlds, side by side.

    python bench/bench_orca.py [--sizes 14,100,400]

Worlds from the generator at the paper's density (14 UAVs and 6 obstacles per 300 m x
300 m; the side grows with sqrt(N)). Both fly the whole world in the same loop; the
figure is the controller's own work per control step: for FEPF the controller call
(fuzzy inference, the k-d tree culling, Algorithm 1), for ORCA the preferred velocities
plus `do_step` (ORCA's neighbour search, linear programs and integration). Physics
(pymunk) is not in FEPF's figure, the metrics in neither. Target: FEPF at least as fast.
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
    """Fly with ORCA, timing the preferred velocities and do_step only."""
    pilot = make_controller("orca", world)
    spent = {"t": 0.0}
    make = pilot.make_engine

    def make_engine(w):
        engine = make(w)
        step = engine.step

        def timed_step(pref, dt):
            t0 = time.perf_counter()
            step(pref, dt)
            spent["t"] += time.perf_counter() - t0
        engine.step = timed_step
        return engine
    pilot.make_engine = make_engine
    call = pilot.__call__

    class Timed:
        name = "orca"
        threshold = pilot.threshold

        def make_engine(self, w):
            return make_engine(w)

        def __call__(self, obs):
            t0 = time.perf_counter()
            out = call(obs)
            spent["t"] += time.perf_counter() - t0
            return out
    flight = fly(world, Timed(), max_time=STEPS * world.dt)
    return flight.steps / spent["t"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="14,100,400")
    args = ap.parse_args()
    print(f"{'UAVs':>5} {'side [m]':>9} {'FEPF [steps/s]':>15} {'ORCA C++ [steps/s]':>19} {'ratio':>7}")
    for n in (int(x) for x in args.sizes.split(",")):
        side = 300.0 * math.sqrt(n / 14)
        world = generate(n, seed=1, n_obstacles=round(6 * n / 14), settings=GeneratorSettings(size=side))
        flight = fly(world, make_controller("fepf", world), max_time=STEPS * world.dt)
        fepf = flight.steps / flight.clock["controller"]
        orca = timed_orca(world)
        print(f"{n:>5} {side:>9.0f} {fepf:>15.0f} {orca:>19.0f} {fepf / orca:>7.3f}")


if __name__ == "__main__":
    main()
