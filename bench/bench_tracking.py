"""What the state tracker (``NAME+track``, simulation/tracking.py) adds to a whole flight.

    python bench/bench_tracking.py [--repeats 5]

A generated world (`generate(N, 1)`: 6 obstacles at every N) flown at the sweep's extreme
level (docs/robustness.md) by FEPF1 and by FEPF1+track, alternately in one process, the
median wall time of each over whole flights to the last arrival, at 14 and 100 UAVs;
printed beside each other as a ratio (the flights differ: the tracked one steers by
other states, so its step count is printed too).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fepf_pymunk import LEVELS, fly, generate, make_controller  # noqa: E402


def timed(world, name: str):
    t0 = time.perf_counter()
    flight = fly(world, make_controller(name, world), seed=1, disturbance=LEVELS["extreme"])
    return time.perf_counter() - t0, flight


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'flight (extreme level)':<28} {'FEPF1+track':>12} {'FEPF1':>9} {'ratio':>7}  steps tracked / not")
    for n in (14, 100):
        world = generate(n, 1)
        for name in ("fepf1", "fepf1+track"):   # numba's cache loaded: nothing compiled in a timed flight
            fly(world, make_controller(name, world), seed=1, disturbance=LEVELS["extreme"], max_time=5 * world.dt)
        plain, tracked, flights = [], [], {}
        for _ in range(args.repeats):
            t, flights["fepf1"] = timed(world, "fepf1")
            plain.append(t)
            t, flights["fepf1+track"] = timed(world, "fepf1+track")
            tracked.append(t)
        a, b = statistics.median(tracked), statistics.median(plain)
        print(f"{f'{n} UAVs, whole flight':<28} {a:>10.2f} s {b:>7.2f} s {a / b:>7.3f}  "
              f"{flights['fepf1+track'].steps} / {flights['fepf1'].steps}")


if __name__ == "__main__":
    main()
