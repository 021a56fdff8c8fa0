"""State tracking: each UAV's seen state filtered before anyone steers by it (``NAME+track``,
docs/robustness.md#tracking).

The sensors (``simulation.air.Sensors``) give every UAV's position and velocity with an
error redrawn each step and ``delay_steps`` late. A controller or a safety filter that
steers by those readings steers by metre-scale noise at the sweep's extreme level. The
tracker is a steady-state Kalman filter on a constant-velocity model, one per UAV and
axis: it predicts each state one control period on, corrects it by the readings with a
fixed gain (the Riccati equation's fixed point, solved once a flight), and carries the
estimate over the readings' delay with its own velocity. Every UAV sees the tracked
states (one broadcast estimate per UAV, as the sensors give one reading per UAV); the
metrics keep the true state.

Its error is known in advance: ``position_sigma`` (per coordinate, the delay included)
is what a safety filter flying with the tracker keeps as the seen positions' error
instead of the raw noise plus the distance the delay can carry a UAV. What it does not
model: a manoeuvre harder than ``accel_sigma`` lags the estimate (the constant-velocity
model's bias), which no sigma covers.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from fepf_pymunk.simulation.step import Wrapping

if TYPE_CHECKING:
    from fepf_pymunk.simulation.step import Observation
    from fepf_pymunk.world.air import Sensing

SUFFIX = "+track"
ACCEL_SIGMA_MPS2 = 3.0   # the model's white acceleration: a UAV's typical change of velocity [m/s^2]
RICCATI_ITERATIONS = 4000   # at most, from P = I (the fixed point is reached long before at dt = 0.05 s)


@dataclass(frozen=True)
class TrackerParams:
    """The tracker's one parameter: how hard the model expects a UAV to manoeuvre."""

    accel_sigma: float = ACCEL_SIGMA_MPS2   # [m/s^2] the constant-velocity model's process noise

    def __post_init__(self) -> None:
        if not (math.isfinite(self.accel_sigma) and self.accel_sigma > 0.0):
            raise ValueError(f"accel_sigma must be a positive number of m/s^2, got {self.accel_sigma!r}")


def steady_state(dt: float, position_noise: float, velocity_noise: float, accel_sigma: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(K, P): the steady-state Kalman gain (2, 2) of the state (position, velocity) of one
    axis from readings of both, and the error covariance (2, 2) after each correction. A
    reading without noise is taken as it is (its gain row the identity's). Solved once per
    set of arguments in a process (copies returned)."""
    k, p = _steady_state(float(dt), float(position_noise), float(velocity_noise), float(accel_sigma))
    return k.copy(), p.copy()


@functools.lru_cache(maxsize=64)
def _steady_state(dt: float, position_noise: float, velocity_noise: float, accel_sigma: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    f = np.array([[1.0, dt], [0.0, 1.0]])
    g = np.array([[0.5 * dt * dt], [dt]])
    q = g @ g.T * accel_sigma ** 2
    r = np.diag([max(position_noise, 1e-9) ** 2, max(velocity_noise, 1e-9) ** 2])
    p = np.eye(2)
    k = np.zeros((2, 2))
    for _ in range(RICCATI_ITERATIONS):
        predicted = f @ p @ f.T + q
        k = predicted @ np.linalg.inv(predicted + r)
        settled = (np.eye(2) - k) @ predicted
        if np.array_equal(settled, p):   # the fixed point, to the last bit
            break
        p = settled
    return k, settled


def carried(p: np.ndarray, dt: float, steps: int, accel_sigma: float) -> np.ndarray:
    """The error covariance ``p`` carried ``steps`` control periods on by the model alone
    (the readings' delay)."""
    f = np.array([[1.0, dt], [0.0, 1.0]])
    g = np.array([[0.5 * dt * dt], [dt]])
    q = g @ g.T * accel_sigma ** 2
    for _ in range(steps):
        p = f @ p @ f.T + q
    return p


@njit(cache=True, _nrt=False)
def _track(seen_pos, seen_vel, est_pos, est_vel, gain, dt, lead, out_pos, out_vel):
    """One period of every UAV's filter (both axes): predict, correct by the readings with
    the fixed ``gain``, and carry the estimate ``lead`` [s] on (the delay) into ``out_*``."""
    k00, k01, k10, k11 = gain[0, 0], gain[0, 1], gain[1, 0], gain[1, 1]
    for i in range(seen_pos.shape[0]):
        for j in range(2):
            p = est_pos[i, j] + dt * est_vel[i, j]
            v = est_vel[i, j]
            ep, ev = seen_pos[i, j] - p, seen_vel[i, j] - v
            p += k00 * ep + k01 * ev
            v += k10 * ep + k11 * ev
            est_pos[i, j], est_vel[i, j] = p, v
            out_pos[i, j] = p + lead * v
            out_vel[i, j] = v


class Tracker:
    """The tracker of one flight: ``observe`` takes the sensors' view and returns the
    tracked one. Built by the loop when the UAVs' view is imperfect."""

    def __init__(self, sensing: "Sensing", dt: float, params: TrackerParams):
        self.params, self.dt = params, dt
        self.gain, corrected = steady_state(dt, sensing.position_noise, sensing.velocity_noise, params.accel_sigma)
        self.lead = sensing.delay_steps * dt
        ahead = carried(corrected, dt, sensing.delay_steps, params.accel_sigma)
        self.position_sigma = float(math.sqrt(ahead[0, 0]))   # [m] per coordinate, the delay included
        self.velocity_sigma = float(math.sqrt(ahead[1, 1]))   # [m/s]
        self._pos: np.ndarray | None = None
        self._vel: np.ndarray | None = None

    def observe(self, obs: "Observation") -> "Observation":
        if self._pos is None:   # the first readings are the first estimate
            self._pos = np.array(obs.positions, dtype=float)
            self._vel = np.array(obs.velocities, dtype=float)
            out_pos, out_vel = self._pos + self.lead * self._vel, self._vel.copy()
            return obs._replace(positions=out_pos, velocities=out_vel)
        assert self._vel is not None
        out_pos, out_vel = np.empty_like(self._pos), np.empty_like(self._vel)
        _track(np.ascontiguousarray(obs.positions, dtype=float), np.ascontiguousarray(obs.velocities, dtype=float),
               self._pos, self._vel, self.gain, self.dt, self.lead, out_pos, out_vel)
        return obs._replace(positions=out_pos, velocities=out_vel)


class Tracked(Wrapping):
    """A controller flown on tracked states (``epf+track``): the loop puts the tracker
    between the sensors and it (and the safety filter, when there is one), since only the
    loop knows the sensors."""

    suffix = SUFFIX

    def __init__(self, inner, params: TrackerParams | None = None):
        super().__init__(inner)
        self.tracker = params if params is not None else TrackerParams()


__all__ = ["ACCEL_SIGMA_MPS2", "SUFFIX", "Tracked", "Tracker", "TrackerParams", "carried", "steady_state"]
