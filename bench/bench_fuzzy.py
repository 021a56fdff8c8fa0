"""The batched Mamdani engine against scikit-fuzzy's ControlSystemSimulation on the same
membership functions and rules, in one run.

    python bench/bench_fuzzy.py          (needs the test extra: scikit-fuzzy)

The engine evaluates a batch of 10,000 input pairs per call; scikit-fuzzy is timed the
way a controller would call it, one evaluation at a time (set inputs, compute), on
universes of 201 input and 1001 output samples, and also in its array mode.
Target: the engine at least 1,000x faster per evaluation.
"""

from __future__ import annotations

import time

import numpy as np
from fepf_pymunk.genome import DEFAULT_GENOME, attractive_fis, repulsive_fis
from fepf_pymunk.oracle import skfuzzy_simulation

BATCH = 10_000


def per_eval_engine(fis, x1, x2, repeats=30) -> float:
    fis(x1, x2)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fis(x1, x2)
        best = min(best, time.perf_counter() - t0)
    return best / len(x1)


def per_eval_skfuzzy_scalar(sim, x1, x2, n=300) -> float:
    t0 = time.perf_counter()
    for k in range(n):
        sim.input["a"], sim.input["b"] = float(x1[k]), float(x2[k])
        sim.compute()
    return (time.perf_counter() - t0) / n


def per_eval_skfuzzy_array(sim, x1, x2, n=2000) -> float:
    t0 = time.perf_counter()
    sim.input["a"], sim.input["b"] = x1[:n], x2[:n]
    sim.compute()
    return (time.perf_counter() - t0) / n


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'figure':<56} {'ours [us]':>10} {'skfuzzy [us]':>13} {'speed-up':>9}")
    for name, fis in (("FIS-1 (attractive)", attractive_fis(DEFAULT_GENOME)),
                      ("FIS-2 (repulsive)", repulsive_fis(DEFAULT_GENOME))):
        a, b = fis.inputs
        x1 = rng.uniform(a.lo, a.c * 1.5, BATCH)
        x2 = rng.uniform(b.lo, min(b.hi, b.c * 1.5), BATCH)
        ours = per_eval_engine(fis, x1, x2)
        sim = skfuzzy_simulation(fis)
        scalar = per_eval_skfuzzy_scalar(sim, x1, x2)
        array = per_eval_skfuzzy_array(skfuzzy_simulation(fis), x1, x2)
        print(f"{name + ', batch 10,000 vs one at a time':<56} {ours * 1e6:>10.3f} {scalar * 1e6:>13.1f} "
              f"{scalar / ours:>8.0f}x")
        print(f"{name + ', batch 10,000 vs skfuzzy array mode':<56} {ours * 1e6:>10.3f} {array * 1e6:>13.1f} "
              f"{array / ours:>8.0f}x")


if __name__ == "__main__":
    main()
