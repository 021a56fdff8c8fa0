"""A batched Mamdani inference engine: two inputs, three terms each, nine rules, one output.

AND = min, implication = min (clip), aggregation = max, centroid defuzzification.

Every variable is a three-term *partition* (neighbouring terms cross over the same
interval, so memberships add up to one). That makes the centroid exact and cheap: a
clipped term is again a trapezoid, and ``max(a, b) = a + b - min(a, b)`` where two
clipped neighbours overlap, so the area and moment of the aggregated output are sums of
closed-form trapezoid areas and moments.

Each formula is written once, as a compiled function of one value over a partition
packed into a row of floats (``Partition.packed``, columns ``P_*`` and ``O_*``): the
memberships (``memberships_at``), the cut levels (``cut_levels_at``), the centroid
(``centroid_at``) and the whole inference (``infer_at``). The FEPF's compiled control step
calls them per interaction; the batch methods here (``Partition.memberships``,
``centroid``, ``MamdaniFIS.__call__``) loop them over arrays. The independent check is
scikit-fuzzy (tests/oracle.py) and values worked out by hand from the definitions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

TERMS = 3  # terms per variable
RULES = TERMS * TERMS

# an input partition packed as a row (Partition.packed): what memberships_at reads
P_LO, P_HI, P_A, P_B, P_RISE1, P_RISE2, P_LOW_TOP, P_RISE0 = range(8)
# an output partition packed as a row (Partition.packed_output): what centroid_at reads.
# O_X0 .. O_WIDTH are three wide (one per term), O_SPAN and O_MIDDLE two (one per crossover)
O_X0, O_X3, O_RISE, O_FALL, O_WIDTH, O_SPAN, O_MIDDLE, O_FALLBACK = 0, 3, 6, 9, 12, 15, 17, 19
PACKED_WIDTH = 20  # floats in a packed row of either kind


@dataclass(frozen=True)
class Partition:
    """Three terms on the universe [lo, hi]:

    * term 0 = trap(lo, low_top, a, b) — a left shoulder when ``low_top == lo``
    * term 1 = tri(a, b, c)
    * term 2 = trap(b, c, hi, hi)      — a right shoulder

    Inputs beyond the universe saturate at its ends.
    """

    name: str
    labels: tuple[str, str, str]
    lo: float
    a: float
    b: float
    c: float
    hi: float
    low_top: float | None = None  # where term 0 reaches 1; None means lo (a shoulder)
    # derived once in __post_init__ (not arguments): the rows the compiled formulas read
    packed: np.ndarray = field(init=False, repr=False, compare=False)         # P_* columns, as an input
    packed_output: np.ndarray = field(init=False, repr=False, compare=False)  # O_* columns, as an output

    def __post_init__(self):
        for key in ("lo", "a", "b", "c", "hi"):
            object.__setattr__(self, key, float(getattr(self, key)))
        top = self.lo if self.low_top is None else self.low_top
        object.__setattr__(self, "low_top", float(top))
        if not (self.lo <= top <= self.a < self.b < self.c < self.hi):
            raise ValueError(f"{self.name}: need lo <= low_top <= a < b < c < hi, got lo={self.lo}, "
                             f"low_top={top}, a={self.a}, b={self.b}, c={self.c}, hi={self.hi}")
        # constants of every evaluation, computed once (the same values the formulas would give)
        row = np.zeros(PACKED_WIDTH)
        row[[P_LO, P_HI, P_A, P_B, P_RISE1, P_RISE2, P_LOW_TOP, P_RISE0]] = (
            self.lo, self.hi, self.a, self.b, 1.0 / (self.b - self.a), 1.0 / (self.c - self.b), top,
            1.0 / (top - self.lo) if top > self.lo else 0.0)
        p = self.corners()
        u, v = np.array([self.a, self.b]), np.array([self.b, self.c])
        out = np.zeros(PACKED_WIDTH)
        for col, values in ((O_X0, p[:, 0]), (O_X3, p[:, 3]), (O_RISE, p[:, 1] - p[:, 0]), (O_FALL, p[:, 3] - p[:, 2]),
                            (O_WIDTH, p[:, 3] - p[:, 0]), (O_SPAN, v - u), (O_MIDDLE, 0.5 * (u + v))):
            out[col:col + len(values)] = values
        out[O_FALLBACK] = 0.5 * (self.lo + self.hi)  # nothing fired: impossible on a partition
        for table in (row, out):
            table.flags.writeable = False
        object.__setattr__(self, "packed", row)
        object.__setattr__(self, "packed_output", out)

    def corners(self) -> np.ndarray:
        """Each term as trapezoid corners [p0, p1, p2, p3] (the triangle has p1 == p2): (3, 4)."""
        return np.array([[self.lo, self.low_top, self.a, self.b], [self.a, self.b, self.b, self.c],
                         [self.b, self.c, self.hi, self.hi]], dtype=float)

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """Crisp values (...) -> memberships (..., 3) (``memberships_at`` for each)."""
        x = np.asarray(x, dtype=float)
        out = np.empty(x.shape + (TERMS,))
        _memberships_many(x.ravel(), self.packed, out.reshape(-1, TERMS))
        return out


def centroid(output: Partition, levels: np.ndarray) -> np.ndarray:
    """Exact centroid of max_k min(levels[:, k], term_k) for each row of levels (B, 3)
    (``centroid_at`` for each)."""
    levels = np.asarray(levels, dtype=float)
    out = np.empty(levels.shape[:-1])
    _centroid_many(np.ascontiguousarray(levels).reshape(-1, TERMS), output.packed_output, out.reshape(-1))
    return out


@dataclass(frozen=True)
class MamdaniFIS:
    """Two input partitions, an output partition and a 3x3 rule table of output term indices."""

    inputs: tuple[Partition, Partition]
    output: Partition
    rules: np.ndarray  # (3, 3): rules[i, j] = output term of "input1 is term i and input2 is term j"
    packed_rules: np.ndarray = field(init=False, repr=False, compare=False)  # (9,) float output term of rule 3 i + j

    def __post_init__(self):
        rules = np.asarray(self.rules, dtype=int)
        if rules.shape != (TERMS, TERMS) or rules.min() < 0 or rules.max() >= TERMS:
            raise ValueError("rules must be a 3x3 table of output term indices 0, 1, 2")
        object.__setattr__(self, "rules", rules)
        packed = rules.ravel().astype(float)
        packed.flags.writeable = False
        object.__setattr__(self, "packed_rules", packed)

    def fire(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """Firing strength of each rule: (B, 9); rule r = 3 * (input-1 term) + (input-2 term)."""
        m1 = self.inputs[0].memberships(x1)
        m2 = self.inputs[1].memberships(x2)
        return np.minimum(m1[..., :, None], m2[..., None, :]).reshape(m1.shape[:-1] + (TERMS * TERMS,))

    def __call__(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """Crisp output for each input pair: (B,) (``infer_at`` for each)."""
        x1, x2 = np.broadcast_arrays(np.asarray(x1, dtype=float), np.asarray(x2, dtype=float))
        out = np.empty(x1.shape)
        _infer_many(np.ascontiguousarray(x1).ravel(), np.ascontiguousarray(x2).ravel(), self.inputs[0].packed,
                    self.inputs[1].packed, self.packed_rules, self.output.packed_output, out.reshape(-1))
        return out

    def rule_texts(self, consequent: str) -> list[str]:
        """The nine rules as sentences, in the order of ``fire``'s columns."""
        a, b = self.inputs
        return [f"If {a.name} is {a.labels[i]} and {b.name} is {b.labels[j]} then {consequent} is "
                f"{self.output.labels[self.rules[i, j]]}" for i in range(TERMS) for j in range(TERMS)]


# ---------------------------------------------------------------- each formula, once
# builtin min / max, not numpy's: of equal arguments they differ only in the sign of zero,
# which no path turns into a different value; a NaN input gives whatever the comparisons give


@njit(cache=True, _nrt=False)
def memberships_at(x, p):
    """The three memberships of crisp ``x`` in packed partition ``p`` (a shoulder, the
    triangle, a shoulder; clipped to [0, 1], ``x`` saturated at the universe's ends)."""
    lo, a, b = p[P_LO], p[P_A], p[P_B]
    x = min(max(x, lo), p[P_HI])
    up1 = (x - a) * p[P_RISE1]
    up2 = (x - b) * p[P_RISE2]
    low = 1.0 - up1
    if p[P_LOW_TOP] > lo:
        low = min(low, (x - lo) * p[P_RISE0])
    return (min(max(low, 0.0), 1.0), min(max(min(up1, 1.0 - up2), 0.0), 1.0), min(max(up2, 0.0), 1.0))


@njit(cache=True, _nrt=False)
def cut_levels_at(a0, a1, a2, b0, b1, b2, rules):
    """Fire (AND = min) the nine rules on the memberships of input 1 (a) and input 2 (b)
    and aggregate (max) into one clip level per output term; ``rules[3 i + j]`` is the
    output term of rule (i, j). A term no rule fires stays at 0."""
    l0 = l1 = l2 = 0.0
    for r in range(RULES):
        a = a0 if r < 3 else (a1 if r < 6 else a2)
        b = b0 if r % 3 == 0 else (b1 if r % 3 == 1 else b2)
        strength = min(a, b)
        term = rules[r]
        if term == 0.0:
            l0 = max(l0, strength)
        elif term == 1.0:
            l1 = max(l1, strength)
        else:
            l2 = max(l2, strength)
    return l0, l1, l2


@njit(cache=True, _nrt=False)
def centroid_at(l0, l1, l2, o):
    """The exact centroid of the output partition ``o`` (packed) clipped at levels l0-l2.

    min(level, trap(p0, p1, p2, p3)) is the trapezoid with corners p0, p0 + level (p1 - p0),
    p3 - level (p3 - p2), p3; where two clipped neighbours overlap, max = a + b - min(a, b),
    and the double-counted min is a symmetric trapezoid of height min(l_k, l_k+1, 1/2)
    centred on the crossover."""
    area = 0.0
    moment = 0.0
    for k in range(TERMS):
        x0, x3 = o[O_X0 + k], o[O_X3 + k]
        level = l0 if k == 0 else (l1 if k == 1 else l2)
        xa = x0 + level * o[O_RISE + k]
        xb = x3 - level * o[O_FALL + k]
        t_area = 0.5 * level * (o[O_WIDTH + k] + (xb - xa))
        t_moment = level * ((xa - x0) * (x0 + 2 * xa) * (1 / 6) + (xb - xa) * (xa + xb) * 0.5
                            + (x3 - xb) * (2 * xb + x3) * (1 / 6))
        if k == 0:
            area, moment = t_area, t_moment
        else:
            area += t_area
            moment += t_moment
    h0 = min(min(l0, l1), 0.5)
    h1 = min(min(l1, l2), 0.5)
    ov0 = h0 * o[O_SPAN] * (1.0 - h0)
    ov1 = h1 * o[O_SPAN + 1] * (1.0 - h1)
    area = area - (ov0 + ov1)
    moment = moment - (ov0 * o[O_MIDDLE] + ov1 * o[O_MIDDLE + 1])
    if area > 1e-300:
        return moment / area
    return o[O_FALLBACK]


@njit(cache=True, _nrt=False)
def infer_at(x1, x2, in1, in2, rules, out):
    """Mamdani inference for one input pair: memberships, cut levels, centroid."""
    a0, a1, a2 = memberships_at(x1, in1)
    b0, b1, b2 = memberships_at(x2, in2)
    l0, l1, l2 = cut_levels_at(a0, a1, a2, b0, b1, b2, rules)
    return centroid_at(l0, l1, l2, out)


@njit(cache=True)
def _memberships_many(x, p, out):
    for m in range(x.shape[0]):
        out[m, 0], out[m, 1], out[m, 2] = memberships_at(x[m], p)


@njit(cache=True)
def _centroid_many(levels, o, out):
    for m in range(levels.shape[0]):
        out[m] = centroid_at(levels[m, 0], levels[m, 1], levels[m, 2], o)


@njit(cache=True)
def _infer_many(x1, x2, in1, in2, rules, o, out):
    for m in range(x1.shape[0]):
        out[m] = infer_at(x1[m], x2[m], in1, in2, rules, o)
