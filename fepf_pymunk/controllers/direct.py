"""`direct`: straight at the goal at full speed, blind to everything; the no-avoidance reference."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fepf_pymunk.controllers.base import steer_force, unit
from fepf_pymunk.simulation.step import RESPONSE_TIME_S, Observation


@dataclass(frozen=True)
class Direct:
    name: str = "direct"

    def __call__(self, obs: Observation) -> np.ndarray:
        heading, dist = unit(obs.goals - obs.positions)
        # full speed, easing off only in the last metre or so so the goal can be reached exactly
        speed = np.minimum(obs.speeds, dist / RESPONSE_TIME_S)
        return steer_force(heading * speed[:, None], obs)
