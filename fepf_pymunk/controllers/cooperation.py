"""Cooperation in crowds: how every shipped potential field (APF, EPF, FEPF) weighs another
UAV, a departure from the paper (docs/model.md, "Cooperation"; docs/crowds.md).

The paper pushes a UAV away from every other UAV in range as from a static obstacle, by
the gap now: in a crowd every neighbour pushes, co-moving ones too, the pushes swamp the
goal's pull and the UAVs circle each other. Here a neighbour pushes only for what it
will do, and every UAV resolves the same encounter the same way, without a plan or a
message, from what it sees (positions and velocities):

- **Anticipation.** A pair that is closing (their gap shrinking) is followed to its
  closest approach within ``horizon`` [s] at their present velocities; the push grows as
  the predicted miss falls below ``safe_miss`` [m] (``need`` = 1 - miss / safe_miss,
  nothing once the miss is safe: no over-correction, so no oscillation) and as the closest
  approach nears (``urgency`` = exp(-t / urgency_s)). A pair that is not closing pushes
  nothing: co-moving neighbours fly in lanes.
- **A passing convention** (``passing``): "natural" (the default), both of a pair widen
  the side their closest approach already lies on (each sees the other on the opposite
  side of it, so the two never pick opposite ways), and a pair dead centre both swerve
  right; "right", every UAV leaves the other on its left, relative to their relative
  motion (head-on: both swerve right; crossing: the one with the other on its right
  gives way behind it, the other passes ahead), unless the closest approach already
  passes clearly on the other side (then both widen it); "left" mirrors it.
- **Following** (``following``, off by default). A conflict with a UAV ahead flying the
  same way (velocities within ``follow_cos``) brakes along the relative motion instead of
  swerving: a queue at a door waits in order of arrival instead of fanning out.

The defaults of the two switches were measured on the training crowds
(``python -m tuning.crowd_rules``, docs/crowd-rules.csv): "natural" without following
was faster, touched less and passed more through doors than keep-right with following.
- **Personal space.** Whatever the motion, a neighbour nearer than ``personal`` [m] (gap)
  pushes straight away, ``personal_strength`` at contact, linearly less to nothing.

Each push is in the field's units (1 commands full speed), added to the method's own
field of the goal and the static obstacles, which stay the paper's. ``mode="none"`` is
the paper's reading, bit for bit. The one definition is ``cooperative_push_at`` (compiled),
used by the numpy paths and by the FEPF's compiled step alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from fepf_pymunk.fuzzy.genome import COOPERATIONS
from fepf_pymunk.world.thresholds import Uncertainty

MODES = COOPERATIONS   # "crowd": the rules below; "none": the paper (defined in fuzzy.genome: a design names it)
PASSINGS = ("right", "left", "natural")
PASSING = "natural"        # chosen on the training crowds (python -m tuning.crowd_rules, docs/crowds.md)
FOLLOWING = False          # ... likewise
# chosen on the training crowds only (python -m tuning.crowd_choice, docs/crowds.md)
HORIZON_S = 2.0            # [s] a closing pair is followed this far ahead
URGENCY_S = 2.5            # [s] a closest approach this far ahead pushes 1/e as hard as one now
STRENGTH = 2.0             # [field units] the push of a certain, imminent collision (1: full speed)
SAFE_MISS_M = 2.0          # [m] a predicted surface miss this wide needs no push (tuning.crowd_rules)
PERSONAL_M = 0.5           # [m] a gap below this pushes straight away, whatever the motion ...
PERSONAL_STRENGTH = 10.0   # ... this hard at contact [field units]
CHOSEN_AT_TAU_M = Uncertainty().tau1   # [m] the threshold the safe miss was chosen for (``for_threshold``)
PAIR_SLACK = 1e-9          # relative and absolute widening of ``Cooperation.pair_reach`` (rounding)
FOLLOW_COS = 0.5           # velocities within 60 degrees: a conflict with the UAV ahead is a queue (brake)
# the packed parameters of ``cooperative_push_at`` (``Cooperation.packed``), by name
(CO_HORIZON, CO_URGENCY, CO_STRENGTH, CO_SAFE_MISS, CO_PERSONAL, CO_PERSONAL_STRENGTH, CO_FOLLOW_COS,
 CO_PASSING, CO_FOLLOWING, CO_PAIR_PER_SPEED, CO_PAIR_BASE) = range(11)
CO_SIZE = 11
PASSING_CODES = {"right": 1.0, "left": -1.0, "natural": 0.0}


@dataclass(frozen=True)
class Cooperation:
    """The crowd rules' parameters (the module's docstring); ``mode="none"``: the paper."""

    mode: str = "crowd"
    horizon: float = HORIZON_S
    urgency_s: float = URGENCY_S
    strength: float = STRENGTH
    safe_miss: float = SAFE_MISS_M
    personal: float = PERSONAL_M
    personal_strength: float = PERSONAL_STRENGTH
    follow_cos: float = FOLLOW_COS
    passing: str = PASSING         # PASSINGS: how a pair decides its sides (chosen: tuning.crowd_rules)
    following: bool = FOLLOWING    # brake behind a UAV going the same way (chosen off: tuning.crowd_rules)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"cooperation must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.passing not in PASSINGS:
            raise ValueError(f"passing must be one of {', '.join(PASSINGS)}, got {self.passing!r}")
        for name in ("horizon", "urgency_s", "strength", "safe_miss", "personal", "personal_strength"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"cooperation {name} must be a number > 0, got {v!r}")
        if not -1.0 <= self.follow_cos <= 1.0:
            raise ValueError(f"follow_cos must be in [-1, 1], got {self.follow_cos!r}")
        if not isinstance(self.following, bool):
            raise ValueError(f"following must be true or false, got {self.following!r}")

    @property
    def on(self) -> bool:
        return self.mode == "crowd"

    @property
    def packed(self) -> np.ndarray:
        """The parameters as ``cooperative_push_at`` takes them (CO_*)."""
        c = np.zeros(CO_SIZE)
        c[[CO_HORIZON, CO_URGENCY, CO_STRENGTH, CO_SAFE_MISS, CO_PERSONAL, CO_PERSONAL_STRENGTH, CO_FOLLOW_COS,
           CO_PASSING, CO_FOLLOWING]] = (self.horizon, self.urgency_s, self.strength, self.safe_miss, self.personal,
                                         self.personal_strength, self.follow_cos, PASSING_CODES[self.passing],
                                         float(self.following))
        # pair_reach_at's line, widened by PAIR_SLACK (relative and absolute) so that rounding cannot leave a
        # pushing pair out
        c[CO_PAIR_PER_SPEED] = self.horizon * (1.0 + PAIR_SLACK)
        c[CO_PAIR_BASE] = max(self.safe_miss, self.personal) * (1.0 + PAIR_SLACK) + PAIR_SLACK
        return c

    def uav_reach(self, velocities: np.ndarray) -> float:
        """[m] the gap beyond which no pair of these UAVs pushes now: ``pair_reach`` at twice
        the fastest present speed (not the speed limits: a UAV the air carries faster still
        pushes), what the numpy paths search within; the compiled step narrows it per pair."""
        v = np.asarray(velocities, dtype=float)
        fastest = float(np.sqrt((v ** 2).sum(axis=1)).max()) if len(v) else 0.0
        return self.pair_reach(2.0 * fastest)

    def for_threshold(self, tau: float) -> "Cooperation":
        """These rules for a controller that keeps the safety threshold ``tau`` [m]: the safe
        miss widened by tau - CHOSEN_AT_TAU_M, so that a pair the rules leave alone passes
        as far outside the controller's own tau as it does outside tau1, where the miss was
        chosen (FEPF1 and EPF: unchanged; FEPF2's tau2 = 4 m: a 4 m miss, not 2 m, which
        entered tau2 3,030 times in the paper's 600 cases against 19 without the rules)."""
        return replace(self, safe_miss=self.safe_miss + max(tau - CHOSEN_AT_TAU_M, 0.0))

    def pair_reach(self, speed_sum: float) -> float:
        """``pair_reach_at`` of these rules."""
        return float(pair_reach_at(speed_sum, self.packed))


NONE = Cooperation(mode="none")


@njit(cache=True, _nrt=False)
def pair_reach_at(speed_sum, c):
    """[m] the gap at or beyond which a pair flying ``speed_sum`` = |v_i| + |v_j| (now)
    pushes exactly nothing (``c``: ``Cooperation.packed``): its closest approach within the
    horizon is at least the gap less speed_sum * horizon away, so a gap of speed_sum *
    horizon + safe miss (and at least the personal space) needs no push; widened for
    rounding. What the neighbour searches keep (the compiled step's pair by pair,
    kernel._uav_neighbours; the numpy paths' at twice the fastest speed,
    ``Cooperation.uav_reach``): a superset of the pairs ``cooperative_push_at`` pushes."""
    return speed_sum * c[CO_PAIR_PER_SPEED] + c[CO_PAIR_BASE]


@njit(cache=True, _nrt=False)
def cooperative_push_at(px, py, vix, viy, vjx, vjy, rr, gap, c):
    """The push on UAV i from UAV j (field units), ``(px, py)`` = x_j - x_i [m], their
    velocities [m/s], ``rr`` their radii's sum and ``gap`` the surface gap now [m];
    ``c``: ``Cooperation.packed``. See the module's docstring."""
    fx = fy = 0.0
    wx, wy = vix - vjx, viy - vjy          # i's motion relative to j
    pw = px * wx + py * wy                 # > 0: closing
    ww = wx * wx + wy * wy                 # 0 even when closing, if the relative speed's square underflows
    if pw > 0.0 and ww > 0.0:
        t = min(pw / ww, c[CO_HORIZON])
        qx, qy = px - wx * t, py - wy * t  # j relative to i at the closest approach
        qn = math.hypot(qx, qy)
        safe = c[CO_SAFE_MISS]
        need = (safe - (qn - rr)) / safe
        if need > 0.0:
            mag = c[CO_STRENGTH] * min(need, 1.0) * math.exp(-t / c[CO_URGENCY])
            wn = math.sqrt(ww)
            dx, dy = wx / wn, wy / wn
            si, sj = math.hypot(vix, viy), math.hypot(vjx, vjy)
            follow = c[CO_FOLLOWING] == 1.0 and vix * vjx + viy * vjy > c[CO_FOLLOW_COS] * si * sj \
                and px * vix + py * viy > 0.0 and si > 0.0 and sj > 0.0
            if follow:                     # a queue: brake along the relative motion
                ux, uy = -dx, -dy
            else:
                convention = c[CO_PASSING]
                rx, ry = dy * convention, -dx * convention   # the side the convention passes on
                lateral = qx * rx + qy * ry                   # > 0: j would pass on that side already
                if convention == 0.0 or lateral > rr + 0.5 * safe:
                    if qn > 0.0:           # widen the closest approach's own side
                        ux, uy = -qx / qn, -qy / qn
                    else:                  # dead centre with no convention: its right
                        ux, uy = dy, -dx
                else:
                    ux, uy = rx, ry
            fx += mag * ux
            fy += mag * uy
    if gap < c[CO_PERSONAL]:
        pn = math.hypot(px, py)
        if pn > 0.0:
            k = c[CO_PERSONAL_STRENGTH] * (1.0 - max(gap, 0.0) / c[CO_PERSONAL])
            fx -= k * px / pn
            fy -= k * py / pn
    return fx, fy


@njit(cache=True)
def cooperative_pushes(pos, vel, radii, i, j, gap, c, out):
    """``cooperative_push_at`` for rows (i[m], j[m], gap[m]) into ``out`` (M, 2)."""
    for m in range(i.shape[0]):
        a, b = i[m], j[m]
        out[m, 0], out[m, 1] = cooperative_push_at(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1], vel[a, 0], vel[a, 1],
                                                   vel[b, 0], vel[b, 1], radii[a] + radii[b], gap[m], c)


def pushes(obs, i: np.ndarray, j: np.ndarray, gap: np.ndarray, cooperation: Cooperation) -> np.ndarray:
    """(M, 2) the cooperative pushes of rows (UAV i[m] pushed by UAV j[m], gap[m])."""
    out = np.zeros((len(i), 2))
    if len(i):
        cooperative_pushes(np.ascontiguousarray(obs.positions, dtype=float),
                           np.ascontiguousarray(obs.velocities, dtype=float),
                           np.ascontiguousarray(obs.radii, dtype=float), np.ascontiguousarray(i, dtype=np.int64),
                           np.ascontiguousarray(j, dtype=np.int64), np.ascontiguousarray(gap, dtype=float),
                           cooperation.packed, out)
    return out


__all__ = ["CHOSEN_AT_TAU_M", "CO_SIZE", "Cooperation", "FOLLOW_COS", "HORIZON_S", "MODES", "NONE", "PAIR_SLACK",
           "PASSINGS", "PERSONAL_M", "PERSONAL_STRENGTH", "SAFE_MISS_M", "STRENGTH", "URGENCY_S",
           "cooperative_push_at", "pair_reach_at", "pushes"]
