"""The controller interface: a pure function from an observation snapshot to forces.

A controller never touches pymunk; the physics adapter applies what it returns. Force
units are newtons on bodies of ``mass`` kilograms (``UAV_MASS_KG`` by default).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from fepf_pymunk.geometry import norm2
from fepf_pymunk.obstacles import ObstacleSet

RESPONSE_TIME_S = 0.2   # [s] time constant of the velocity-tracking autopilot
MAX_ACCEL = 20.0        # [m/s^2] thrust limit of the autopilot (about 2 g)


class Observation(NamedTuple):
    """What every UAV knows at one control step (the paper assumes cooperative UAVs).

    Immutable; a named tuple rather than a frozen dataclass because the loop makes one
    every control step and a frozen dataclass's constructor costs several microseconds
    (``_replace`` makes a changed copy). The arrays are the loop's: a controller reads
    them and must not write to them."""

    time: float              # [s]
    dt: float                # control period [s]
    positions: np.ndarray    # (N, 2) [m]; a parked UAV keeps its last position
    velocities: np.ndarray   # (N, 2) [m/s]
    radii: np.ndarray        # (N,) [m]
    speeds: np.ndarray       # (N,) velocity limits [m/s]
    masses: np.ndarray       # (N,) [kg]
    goals: np.ndarray        # (N, 2) [m]
    active: np.ndarray       # (N,) bool: still flying (not parked at its goal)
    obstacles: ObstacleSet   # static geometry
    size: tuple[float, float]  # region width, height [m]


class Controller(Protocol):
    @property
    def name(self) -> str:
        """The controller's name in summaries and CSVs (read-only)."""

    def __call__(self, obs: Observation) -> np.ndarray:
        """One force per UAV, shape (N, 2) [N]; rows of inactive UAVs are ignored."""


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
