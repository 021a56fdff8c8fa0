"""APF (Khatib) and EPF (Choi et al.): Eqs. (1)-(5), the EPF adding Algorithm 1's rotation;
with ``cooperation`` on, another UAV pushes by the crowd rules (controllers/cooperation.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fepf_pymunk.controllers.blocking import BlockingPair
from fepf_pymunk.controllers.cooperation import NONE, Cooperation
from fepf_pymunk.controllers.fields import field_to_force, find_interactions, line_fade, total_field
from fepf_pymunk.simulation.step import Observation
from fepf_pymunk.world.geometry import norm2
from fepf_pymunk.world.thresholds import Uncertainty

K_ATTRACTIVE = 1.0        # k_a: with n_a = 1 the attraction is 1, i.e. full speed
N_ATTRACTIVE = 1.0        # n_a
K_REPULSIVE = 200.0       # k_r [m^(n_r + 1)]: at 5 m clearance the push is 2.7 x the attraction
N_REPULSIVE = 2.0         # n_r
INFLUENCE_M = 30.0        # d_o [m]: the paper's 30 m influence range (Sec. 4.1.2)
MIN_DISTANCE_M = 0.1      # [m] distances are floored here so the field stays finite at contact


@dataclass(frozen=True)
class PotentialField:
    """Khatib's fields; ``rotated`` turns APF into EPF. Distances are surface clearances."""

    name: str = "apf"
    rotated: bool = False
    k_a: float = K_ATTRACTIVE
    n_a: float = N_ATTRACTIVE
    k_r: float = K_REPULSIVE
    n_r: float = N_REPULSIVE
    d_o: float = INFLUENCE_M
    blocking: tuple[BlockingPair, ...] = ()
    threshold: float = 0.0
    cooperation: Cooperation = NONE   # how another UAV pushes: the paper's way (NONE) or the crowd rules

    def attractive(self, obs: Observation) -> np.ndarray:
        """|f_a| = k_a n_a d^(n_a - 1), Eq. (3)."""
        d = np.maximum(norm2(obs.goals - obs.positions), MIN_DISTANCE_M)
        return self.k_a * self.n_a * d ** (self.n_a - 1.0)

    def repulsive(self, clearance: np.ndarray) -> np.ndarray:
        """|f_r| = k_r n_r (1/d - 1/d_o)^(n_r - 1) / d^2 inside d_o, Eq. (4)."""
        d = np.maximum(clearance, MIN_DISTANCE_M)
        inside = d <= self.d_o
        base = np.maximum(1.0 / d - 1.0 / self.d_o, 0.0)
        return np.where(inside, self.k_r * self.n_r * base ** (self.n_r - 1.0) / d ** 2, 0.0)

    def __call__(self, obs: Observation) -> np.ndarray:
        coop = self.cooperation
        uav_reach = coop.uav_reach(obs.velocities) if coop.on and len(obs.speeds) else None
        inter = find_interactions(obs, self.d_o, threshold=self.threshold, blocking=self.blocking, uav_reach=uav_reach)
        repulsive = self.repulsive(inter.clearance)
        if obs.goal_distance is not None:   # routed: static obstacles push as the line to the route's point nears them
            repulsive = repulsive * line_fade(obs, inter, self.threshold or Uncertainty().tau1)
        field = total_field(obs, self.attractive(obs), inter, repulsive, self.rotated, coop)
        return field_to_force(obs, field)
