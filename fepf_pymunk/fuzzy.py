"""A batched Mamdani inference engine: two inputs, three terms each, nine rules, one output.

AND = min, implication = min (clip), aggregation = max, centroid defuzzification.

Every variable is a three-term *partition* (neighbouring terms cross over the same
interval, so memberships add up to one). That makes the centroid exact and cheap: a
clipped term is again a trapezoid, and ``max(a, b) = a + b - min(a, b)`` where two
clipped neighbours overlap, so the area and moment of the aggregated output are sums of
closed-form trapezoid areas and moments. A batch of input pairs is a few dozen numpy
operations on (B,) arrays; there is no loop per pair, per rule or per sample point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TERMS = 3  # terms per variable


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
    # derived once in __post_init__ (not arguments): the memberships' slopes, the centroid's clip constants
    _slopes: tuple[float, float, float] = field(init=False, repr=False, compare=False, default=(0.0, 0.0, 0.0))
    _clip: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self):
        for key in ("lo", "a", "b", "c", "hi"):
            object.__setattr__(self, key, float(getattr(self, key)))
        top = self.lo if self.low_top is None else self.low_top
        object.__setattr__(self, "low_top", float(top))
        if not (self.lo <= top <= self.a < self.b < self.c < self.hi):
            raise ValueError(f"{self.name}: need lo <= low_top <= a < b < c < hi, got lo={self.lo}, "
                             f"low_top={top}, a={self.a}, b={self.b}, c={self.c}, hi={self.hi}")
        # constants of every evaluation, computed once (the same values the formulas would give)
        object.__setattr__(self, "_slopes", (1.0 / (self.b - self.a), 1.0 / (self.c - self.b),
                                             1.0 / (top - self.lo) if top > self.lo else 0.0))
        p = self.corners()
        p.flags.writeable = False
        u, v = np.array([self.a, self.b]), np.array([self.b, self.c])
        object.__setattr__(self, "_clip", (p[:, 0], p[:, 3], p[:, 1] - p[:, 0], p[:, 3] - p[:, 2], p[:, 3] - p[:, 0],
                                           v - u, 0.5 * (u + v)))

    def corners(self) -> np.ndarray:
        """Each term as trapezoid corners [p0, p1, p2, p3] (the triangle has p1 == p2): (3, 4)."""
        return np.array([[self.lo, self.low_top, self.a, self.b], [self.a, self.b, self.b, self.c],
                         [self.b, self.c, self.hi, self.hi]], dtype=float)

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """Crisp values (...) -> memberships (..., 3). (minimum/maximum, not np.clip: on
        the small batches of one control step np.clip's overhead dominates.)"""
        x = np.minimum(np.maximum(np.asarray(x, dtype=float), self.lo), self.hi)
        rise1, rise2, rise0 = self._slopes
        up1 = (x - self.a) * rise1
        up2 = (x - self.b) * rise2
        low = 1.0 - up1
        if self.low_top is not None and self.low_top > self.lo:
            low = np.minimum(low, (x - self.lo) * rise0)
        out = np.stack([low, np.minimum(up1, 1.0 - up2), up2], axis=-1)
        return np.minimum(np.maximum(out, 0.0), 1.0)


def centroid(output: Partition, levels: np.ndarray) -> np.ndarray:
    """Exact centroid of max_k min(levels[:, k], term_k) for each row of levels (B, 3).

    min(level, trap(p0, p1, p2, p3)) is the trapezoid with corners p0, p0 + level (p1 - p0),
    p3 - level (p3 - p2), p3 and height ``level``; all three terms at once, (B, 3).
    """
    levels = np.asarray(levels, dtype=float)
    x0, x3, rise, fall, width, span, middle = output._clip
    x1 = x0 + levels * rise
    x2 = x3 - levels * fall
    area = (0.5 * levels * (width + (x2 - x1))).sum(axis=-1)
    moment = (levels * ((x1 - x0) * (x0 + 2 * x1) * (1 / 6) + (x2 - x1) * (x1 + x2) * 0.5
                        + (x3 - x2) * (2 * x2 + x3) * (1 / 6))).sum(axis=-1)
    # subtract the double-counted overlap min(g_k, g_k+1) on each crossover interval [u, v]:
    # a symmetric trapezoid of height min(level_k, level_k+1, 1/2), centred on (u + v) / 2
    h = np.minimum(np.minimum(levels[..., :-1], levels[..., 1:]), 0.5)        # (B, 2)
    overlap = h * span * (1.0 - h)
    area = area - overlap.sum(axis=-1)
    moment = moment - (overlap * middle).sum(axis=-1)
    fallback = 0.5 * (output.lo + output.hi)  # nothing fired: impossible on a partition
    return np.where(area > 1e-300, moment / np.where(area > 1e-300, area, 1.0), fallback)


@dataclass(frozen=True)
class MamdaniFIS:
    """Two input partitions, an output partition and a 3x3 rule table of output term indices."""

    inputs: tuple[Partition, Partition]
    output: Partition
    rules: np.ndarray  # (3, 3): rules[i, j] = output term of "input1 is term i and input2 is term j"
    _masks: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        rules = np.asarray(self.rules, dtype=int)
        if rules.shape != (TERMS, TERMS) or rules.min() < 0 or rules.max() >= TERMS:
            raise ValueError("rules must be a 3x3 table of output term indices 0, 1, 2")
        object.__setattr__(self, "rules", rules)
        # onehot[r, k] = 1 when rule r (flattened row-major) concludes output term k
        object.__setattr__(self, "_masks", (rules.ravel()[:, None] == np.arange(TERMS)).astype(float))

    def fire(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """Firing strength of each rule: (B, 9); rule r = 3 * (input-1 term) + (input-2 term)."""
        m1 = self.inputs[0].memberships(x1)
        m2 = self.inputs[1].memberships(x2)
        return np.minimum(m1[..., :, None], m2[..., None, :]).reshape(m1.shape[:-1] + (TERMS * TERMS,))

    def cut_levels(self, strengths: np.ndarray) -> np.ndarray:
        """Aggregate rule strengths into one clip level per output term (max): (B, 3)."""
        return np.max(strengths[..., :, None] * self._masks, axis=-2)

    def __call__(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """Crisp output for each input pair: (B,)."""
        return centroid(self.output, self.cut_levels(self.fire(x1, x2)))

    def rule_texts(self, consequent: str) -> list[str]:
        """The nine rules as sentences, in the order of ``fire``'s columns."""
        a, b = self.inputs
        return [f"If {a.name} is {a.labels[i]} and {b.name} is {b.labels[j]} then {consequent} is "
                f"{self.output.labels[self.rules[i, j]]}" for i in range(TERMS) for j in range(TERMS)]
