"""The controller interface: a pure function from an observation snapshot to forces.

A controller never touches pymunk; the physics adapter applies what it returns. Force
units are newtons on bodies of ``mass`` kilograms (``UAV_MASS_KG`` by default).
"""

from __future__ import annotations

import numpy as np

from fepf_pymunk.geometry import norm2
from fepf_pymunk.step import ForceController, Observation, VelocityController

__all__ = ["Controller", "Observation", "steer_force", "unit", "RESPONSE_TIME_S", "MAX_ACCEL"]

RESPONSE_TIME_S = 0.2   # [s] time constant of the velocity-tracking autopilot
MAX_ACCEL = 20.0        # [m/s^2] thrust limit of the autopilot (about 2 g)


Controller = ForceController | VelocityController   # what a name on the command line builds


def steer_force(v_desired: np.ndarray, obs: Observation,
                response_time: float = RESPONSE_TIME_S, max_accel: float = MAX_ACCEL) -> np.ndarray:
    """Force that drives each velocity toward ``v_desired`` (a first-order autopilot)."""
    accel = (v_desired - obs.velocities) / response_time
    norm = norm2(accel)
    accel = accel * np.minimum(1.0, max_accel / np.maximum(norm, 1e-12))[:, None]
    return obs.masses[:, None] * accel


def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise unit vectors and norms; a zero row stays zero."""
    norm = norm2(v)
    return v / np.where(norm > 0, norm, 1.0)[..., None], norm
