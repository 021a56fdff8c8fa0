"""Named limits on what a world file may ask for, checked before anything is flown.

Two kinds (docs/world-format.md, "Limits"):

- **Meaning** (always enforced when a world is loaded): every coordinate within
  ``MAX_COORDINATE_M`` of the origin, where a float64 still resolves 1e-10 m (its spacing
  at 1e6 is 1.2e-10 m, a millionth of the physics' smallest step of 0.1 m); radii and
  the goal tolerance at least ``MIN_LENGTH_M``; a UAV no wider than a fraction of the
  region; polygons of at most ``MAX_POLYGON_VERTICES`` vertices.
- **Budget** (a flight's cost, knowable from the file: ``check_budget``): control steps
  (max_time / dt), physics substeps per control step (the fastest UAV's speed x dt over
  the 0.1 m a substep may move), and the memory of the recorded trajectory. Each has a
  limit a user may lift on purpose (``run --lift-limits``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fepf_pymunk.util.errors import InputError

UAV_MASS_KG = 1.0                 # [kg] every UAV's mass: a small commercial quadcopter
MAX_COORDINATE_M = 1.0e6          # [m] |x|, |y| of every point and the region's size
MIN_LENGTH_M = 1.0e-3             # [m] the smallest radius (UAV or circle) and goal tolerance
MAX_UAV_RADIUS_FRACTION = 0.1     # a UAV's radius is at most this fraction of the region's shorter side
MAX_POLYGON_VERTICES = 10_000     # per polygon or point cloud

MAX_CONTROL_STEPS = 1_000_000     # max_time / dt: 13.9 h of flight at the paper's dt = 0.05 s
MAX_SUBSTEPS = 1_000              # physics substeps per control step (speed x dt / 0.1 m)
MAX_RECORD_BYTES = 4 * 1024 ** 3  # [bytes] the recorded trajectory (positions, velocities, flags)
RECORD_BYTES_PER_UAV = 2 * 2 * 8 + 1   # positions and velocities (float64 pairs) and the active flag
RECORD_BYTES_PER_ROW = 2 * 8           # the time and the step index


@dataclass(frozen=True)
class Budget:
    """The budget limits a flight is held to; ``Budget.lifted()`` holds it to none."""

    control_steps: float = MAX_CONTROL_STEPS
    substeps: float = MAX_SUBSTEPS
    record_bytes: float = MAX_RECORD_BYTES

    @classmethod
    def lifted(cls) -> "Budget":
        return cls(math.inf, math.inf, math.inf)


def in_range(t, key: str, v: tuple[float, float]) -> tuple[float, float]:
    """A point or size of table ``t`` (schema.Table) within MAX_COORDINATE_M, where float64
    resolves 1e-10 m; else t's error naming the key."""
    if max(abs(v[0]), abs(v[1])) > MAX_COORDINATE_M:
        raise t.error(key, f"({v[0]:g}, {v[1]:g}) is beyond {MAX_COORDINATE_M:g} m (limits.MAX_COORDINATE_M: "
                           "past it float arithmetic no longer resolves the physics' steps)")
    return v


def _count(x: float) -> str:
    return f"{x:,.0f}" if x < 1e15 else f"{x:.3g}"


def control_steps(max_time: float, dt: float) -> float:
    """Control periods in ``max_time`` (inf where the ratio overflows: never a traceback)."""
    ratio = max_time / dt - 1e-9
    return math.ceil(ratio) if math.isfinite(ratio) else math.inf


def record_bytes(steps: float, n_uavs: int, record_every: int = 1) -> float:
    rows = steps + 1 if record_every == 1 else steps // record_every + 2
    return rows * (n_uavs * RECORD_BYTES_PER_UAV + RECORD_BYTES_PER_ROW)


def check_budget(world, *, max_time: float | None = None, record_every: int = 1,
                 max_substep_travel_m: float = 0.1, budget: Budget = Budget()) -> None:
    """Refuse a flight whose cost is out of bounds, naming the field to change."""
    limit = world.max_time if max_time is None else max_time
    steps = control_steps(limit, world.dt)
    if not math.isfinite(steps):   # not a budget: no flight counts its steps
        raise InputError(world.source, "world.max_time",
                         f"max_time / dt = {limit:g} / {world.dt:g} s is too large to count control steps")
    lift = "; or run with --lift-limits"
    if steps > budget.control_steps:
        raise InputError(world.source, "world.max_time",
                         f"max_time / dt = {limit:g} / {world.dt:g} s is {_count(steps)} control steps, more than "
                         f"the {budget.control_steps:,.0f} allowed (limits.MAX_CONTROL_STEPS): lower max_time or "
                         f"raise dt{lift}")
    fastest = max(range(len(world.uavs)), key=lambda i: world.uavs[i].speed)
    substeps = math.ceil(world.uavs[fastest].speed * world.dt / max_substep_travel_m)
    if substeps > budget.substeps:
        raise InputError(world.source, f"uav[{fastest}].speed",
                         f"{world.uavs[fastest].speed:g} m/s x dt {world.dt:g} s needs {substeps:,} physics "
                         f"substeps a control step (0.1 m each), more than the {budget.substeps:,.0f} allowed "
                         f"(limits.MAX_SUBSTEPS): lower the speed or world.dt{lift}")
    need = record_bytes(steps, len(world.uavs), record_every)
    if need > budget.record_bytes:
        raise InputError(world.source, "world.max_time",
                         f"recording up to {_count(steps)} steps of {len(world.uavs)} UAVs takes "
                         f"{need / 1024 ** 3:,.1f} GiB, more than the {budget.record_bytes / 1024 ** 3:g} GiB "
                         f"allowed (limits.MAX_RECORD_BYTES): lower max_time, record fewer states "
                         f"(--record-every K){lift}")
