"""The same fuzzy system built in scikit-fuzzy (the test oracle and the benchmark reference).

scikit-fuzzy is a test extra: import this module only where it is installed.
"""

from __future__ import annotations

import numpy as np
import skfuzzy
from skfuzzy import control as ctrl

from fepf_pymunk.fuzzy.engine import MamdaniFIS, Partition


def _universe(p: Partition, n: int, extra=()) -> np.ndarray:
    """n samples plus every corner, so skfuzzy's interpolation of the memberships is exact."""
    return np.union1d(np.linspace(p.lo, p.hi, n), np.concatenate([p.corners().ravel(), np.asarray(extra, float)]))


def skfuzzy_simulation(fis: MamdaniFIS, in_samples: int = 201, out_samples: int = 1001
                       ) -> ctrl.ControlSystemSimulation:
    """A ControlSystemSimulation with inputs "a", "b" and output "o"; the output universe
    also holds the two crossover midpoints, where neighbouring terms' edges cross."""
    a, b, out = fis.inputs[0], fis.inputs[1], fis.output
    va = ctrl.Antecedent(_universe(a, in_samples), "a")
    vb = ctrl.Antecedent(_universe(b, in_samples), "b")
    vo = ctrl.Consequent(_universe(out, out_samples, [(out.a + out.b) / 2, (out.b + out.c) / 2]), "o",
                         defuzzify_method="centroid")
    for var, part in ((va, a), (vb, b)):
        for k in range(3):
            var[part.labels[k]] = skfuzzy.trapmf(var.universe, list(part.corners()[k]))
    for k in sorted(set(fis.rules.ravel())):  # skfuzzy's array mode breaks on a term no rule uses
        vo[out.labels[k]] = skfuzzy.trapmf(vo.universe, list(out.corners()[k]))
    rules = [ctrl.Rule(va[a.labels[i]] & vb[b.labels[j]], vo[out.labels[fis.rules[i, j]]])
             for i in range(3) for j in range(3)]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def skfuzzy_outputs(fis: MamdaniFIS, x1: np.ndarray, x2: np.ndarray, out_samples: int = 4001) -> np.ndarray:
    """scikit-fuzzy's crisp outputs for a batch (its array mode), inputs clipped to the universes."""
    sim = skfuzzy_simulation(fis, out_samples=out_samples)
    a, b = fis.inputs
    sim.input["a"] = np.clip(x1, a.lo, a.hi)
    sim.input["b"] = np.clip(x2, b.lo, b.hi)
    sim.compute()
    return np.asarray(sim.output["o"])
