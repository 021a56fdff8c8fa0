"""Eq. (10): F = sum of the UAVs' path lengths + rho, the penalties for undesired flights.

Each penalty is a whole number of *bounds*, B = sum over UAVs of speed x max_time, the
farthest any flight of that world can go. With every factor at least 1, any penalised
flight scores at least B, and no clean flight can score more than B: every penalised run
is worse than every clean one.
"""

from __future__ import annotations

import math
import traceback
from dataclasses import asdict, dataclass

import numpy as np

from fepf_pymunk.controllers.fepf import Fepf
from fepf_pymunk.params import FepfParams
from fepf_pymunk.simulation import fly
from fepf_pymunk.thresholds import Uncertainty
from fepf_pymunk.world import WorldSpec

FAILURE_BOUNDS = 1000.0  # an evaluation that raised or gave NaN scores this many bounds per world
GIVE_UP_AFTER_S = 20.0   # [s] a flight in which no UAV gets 1 m closer to its goal for this long is
                         # ended early: its UAVs count as not arrived (saves evaluating hopeless genomes)


@dataclass(frozen=True)
class Penalties:
    """Penalty per event, in bounds B of the world (see the module docstring)."""

    uav_contact: float = 2.0       # per contact between two UAVs
    obstacle_contact: float = 2.0  # per contact between a UAV and an obstacle
    out_of_region: float = 2.0     # per exit from the region
    threshold: float = 1.0         # per entry into the safety threshold tau
    not_arrived: float = 2.0       # per UAV not at its goal by max_time: worse than a threshold entry

    def __post_init__(self):
        for key, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 1.0):
                raise ValueError(f"penalty {key} must be at least 1 bound (so that any penalised run is worse "
                                 f"than any clean one), got {value}")


def bound(world: WorldSpec) -> float:
    """B: the farthest all the UAVs of a world can fly together [m]."""
    return float(sum(u.speed for u in world.uavs) * world.max_time)


@dataclass(frozen=True)
class Score:
    fitness: float
    path_length: float
    uav_contacts: int = 0
    obstacle_contacts: int = 0
    exits: int = 0
    threshold_violations: int = 0
    not_arrived: int = 0
    error: str = ""


def score_flight(world: WorldSpec, genome: np.ndarray, threshold_m: float, penalties: Penalties) -> Score:
    params = FepfParams(np.asarray(genome, dtype=float), threshold_m, threshold_m, Uncertainty(), {})
    flight = fly(world, Fepf.build(world, params), threshold=threshold_m, give_up_after=GIVE_UP_AFTER_S)
    uav = sum(1 for c in flight.contacts if c.b_index >= 0)
    obstacle = len(flight.contacts) - uav
    exits = len(flight.exits)
    violations = int(flight.threshold_violations.sum())
    missing = int(np.isnan(flight.arrival_time).sum())
    path = float(flight.path_length.sum())
    rho = bound(world) * (penalties.uav_contact * uav + penalties.obstacle_contact * obstacle
                          + penalties.out_of_region * exits + penalties.threshold * violations
                          + penalties.not_arrived * missing)
    return Score(path + rho, path, uav, obstacle, exits, violations, missing)


def evaluate(task: tuple) -> Score:
    """One individual on every training world, summed; never raises (a failure is scored)."""
    genome, worlds, threshold_m, penalties = task
    total = Score(0.0, 0.0)
    try:
        for world in worlds:
            s = score_flight(world, genome, threshold_m, penalties)
            total = Score(total.fitness + s.fitness, total.path_length + s.path_length,
                          total.uav_contacts + s.uav_contacts, total.obstacle_contacts + s.obstacle_contacts,
                          total.exits + s.exits, total.threshold_violations + s.threshold_violations,
                          total.not_arrived + s.not_arrived)
        if not math.isfinite(total.fitness):
            raise FloatingPointError(f"fitness is {total.fitness}")
        return total
    except Exception as exc:  # a broken evaluation is a penalised individual, never a crashed run
        worst = FAILURE_BOUNDS * sum(bound(w) for w in worlds)
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        return Score(worst, float("nan"), error=detail)
