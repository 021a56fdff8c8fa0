"""The flight loop: observe, control, step the physics, record; one function, any controller."""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from fepf_pymunk.controllers.base import Controller, Observation
from fepf_pymunk.geometry import norm2
from fepf_pymunk.physics import UAV_MASS_KG, AirSpace, Contact
from fepf_pymunk.thresholds import Uncertainty
from fepf_pymunk.world import WorldSpec


PROGRESS_M = 1.0  # [m] what counts as progress toward a goal for give_up_after


@dataclass(frozen=True)
class RegionExit:
    time: float   # [s]
    uav: str
    index: int


@dataclass
class Flight:
    """Everything a run produced: trajectories for pictures, events and running metrics."""

    world: WorldSpec
    controller: str
    times: np.ndarray          # (T+1,) [s]
    positions: np.ndarray      # (T+1, N, 2) [m]
    velocities: np.ndarray     # (T+1, N, 2) [m/s]
    active: np.ndarray         # (T+1, N) bool: flying at that sample
    arrival_time: np.ndarray   # (N,) [s], NaN if it never arrived
    path_length: np.ndarray    # (N,) [m]
    min_separation: np.ndarray  # (N,) [m] smallest gap to any other UAV or obstacle
    separation_log: np.ndarray  # (T+1,) [m] smallest gap of any UAV at each step (inf: nobody flying)
    contacts: list[Contact]
    exits: list[RegionExit]
    steps: int
    wall_seconds: float
    threshold: float = 0.0     # tau [m]
    threshold_violations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # (N,) entries
    gave_up: bool = False      # ended early by give_up_after
    seed: int | None = None
    clock: dict = field(default_factory=dict)  # wall seconds: "observe" (the snapshot), "controller", "physics"
    extra: dict = field(default_factory=dict)

    @property
    def sim_time(self) -> float:
        return float(self.times[-1])


def separations(positions: np.ndarray, radii: np.ndarray, active: np.ndarray,
                world: WorldSpec) -> np.ndarray:
    """Smallest surface-to-surface gap from each active UAV to any other active UAV or any
    obstacle's true shape, never negative; inactive UAVs get +inf.

    Exact, but not dense: each UAV is checked against its few nearest centres (k-d tree)
    and only rows whose answer those cannot prove are compared with everything.
    """
    idx = np.flatnonzero(active)
    out = np.full(len(positions), np.inf)
    if len(idx) == 0:
        return out
    p, r = positions[idx], radii[idx]
    best = _nearest_uav_gap(p, r)
    obstacles = world.obstacle_set
    if len(obstacles):
        best = np.minimum(best, _nearest_obstacle_gap(p, r, obstacles))
    out[idx] = np.maximum(best, 0.0)
    return out


NEAREST_CANDIDATES = 6  # centres each UAV is checked against before any fallback
DENSE_PAIRS = 256       # up to this many pairs, comparing everything is cheaper than a k-d tree


def _nearest_uav_gap(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    n = len(p)
    if n < 2:
        return np.full(n, np.inf)
    if n * n <= DENSE_PAIRS:
        gap = norm2(p[:, None] - p[None]) - r[:, None] - r[None]
        np.fill_diagonal(gap, np.inf)
        return gap.min(axis=1)
    k = min(n, NEAREST_CANDIDATES + 1)
    d, j = cKDTree(p).query(p, k=k)
    d, j = d[:, 1:], j[:, 1:]  # the first hit is the UAV itself
    best = (d - r[:, None] - r[j]).min(axis=1)
    if k < n:  # anyone beyond the k-th centre is at least this far away
        loose = np.flatnonzero(best > d[:, -1] - r - r.max())
        if len(loose):
            gap = np.linalg.norm(p[loose, None] - p[None], axis=2) - r[loose, None] - r[None]
            gap[np.arange(len(loose)), loose] = np.inf
            best[loose] = gap.min(axis=1)
    return best


def _nearest_obstacle_gap(p: np.ndarray, r: np.ndarray, obstacles) -> np.ndarray:
    n, m = len(p), len(obstacles)
    if n * m <= DENSE_PAIRS:
        # exact for the obstacle whose enclosing circle is nearest, then only for those whose
        # enclosing circle is nearer than that answer: the rest cannot be closer
        lower = norm2(p[:, None] - obstacles.bound_center[None]) - obstacles.bound_radius[None] - r[:, None]
        first = np.argmin(lower, axis=1)
        surf, _ = obstacles.surface_pairs(p, first, hull=False)
        best = surf - r
        ui, ki = np.nonzero(lower < best[:, None])
        keep = ki != first[ui]
        if keep.any():
            ui, ki = ui[keep], ki[keep]
            surf, _ = obstacles.surface_pairs(p[ui], ki, hull=False)
            np.minimum.at(best, ui, surf - r[ui])
        return best
    k = min(m, NEAREST_CANDIDATES)
    d, kk = obstacles.bound_tree.query(p, k=k)
    d, kk = d.reshape(n, k), kk.reshape(n, k)
    surf, _ = obstacles.surface_pairs(np.repeat(p, k, axis=0), kk.ravel(), hull=False)
    best = (surf.reshape(n, k) - r[:, None]).min(axis=1)
    if k < m:  # obstacles beyond the k-th centre are at least this far away
        loose = np.flatnonzero(best > d[:, -1] - obstacles.bound_radius.max() - r)
        if len(loose):
            best[loose] = obstacles.clearance(p[loose], r[loose]).min(axis=1)
    return best


SEPARATION_CHUNK_ROWS = 50_000  # (step, UAV) rows measured against the obstacles at once


def separation_history(positions: np.ndarray, radii: np.ndarray, active: np.ndarray,
                       world: WorldSpec) -> np.ndarray:
    """``separations`` for every step of a flight at once: (T+1, N) from positions (T+1, N, 2)
    and the (T+1, N) mask of who was flying. Measured after the flight, because nothing in
    it steers; the same exact per-pair gaps and minima as step-by-step, bit for bit (tested),
    without a few dozen small numpy calls per step."""
    steps, n = active.shape
    best = np.full((steps, n), np.inf)  # stays inf where nobody is flying
    if n > 1:
        if n * n <= DENSE_PAIRS:
            gap = norm2(positions[:, :, None] - positions[:, None]) - radii[:, None] - radii[None]
            pair_on = active[:, :, None] & active[:, None, :]
            pair_on[:, np.arange(n), np.arange(n)] = False
            best = np.where(pair_on, gap, np.inf).min(axis=2)
        else:
            for t in range(steps):
                idx = np.flatnonzero(active[t])
                if len(idx) > 1:
                    best[t, idx] = _nearest_uav_gap(positions[t, idx], radii[idx])
    obstacles = world.obstacle_set
    t_of, i_of = np.nonzero(active)
    if len(obstacles):
        for lo in range(0, len(t_of), SEPARATION_CHUNK_ROWS):
            t, i = t_of[lo:lo + SEPARATION_CHUNK_ROWS], i_of[lo:lo + SEPARATION_CHUNK_ROWS]
            best[t, i] = np.minimum(best[t, i], _nearest_obstacle_gap(positions[t, i], radii[i], obstacles))
    return np.maximum(best, 0.0)


def threshold_entries(sep: np.ndarray, active: np.ndarray, threshold: float) -> np.ndarray:
    """Entries of each UAV into the threshold (N,): below it at the start, or a flying
    step below it after a step above it; a UAV that stops flying keeps its last state."""
    below = sep < threshold
    steps = np.arange(len(sep))[:, None]
    last = np.maximum.accumulate(np.where(active, steps, 0), axis=0)  # last flying step so far
    prev = np.take_along_axis(below, np.vstack([np.zeros((1, sep.shape[1]), dtype=int), last[:-1]]), axis=0)
    entering = active[1:] & below[1:] & ~prev[1:]
    return below[0].astype(int) + entering.sum(axis=0)


def fly(world: WorldSpec, controller: Controller, *, seed: int | None = None,
        max_time: float | None = None, threshold: float | None = None,
        give_up_after: float | None = None) -> Flight:
    """Fly a world to completion (every UAV parked) or ``max_time``.

    ``threshold`` is the safety threshold tau [m] whose violations are counted; by
    default the controller's own, else tau1 of the paper's uncertainties.
    ``give_up_after`` [s]: end the flight early when every flying UAV is either stuck (it
    has not come ``PROGRESS_M`` closer to its goal than ever before for that long:
    circling, trapped) or can no longer arrive in time even flying straight at its speed
    limit; the flight then ends there with those UAVs not arrived.
    """
    if threshold is None:
        threshold = getattr(controller, "threshold", None) or Uncertainty().tau1
    wall = _time.perf_counter()
    # a controller with its own simulator (ORCA) brings it; the others fly on pymunk
    air = controller.make_engine(world) if hasattr(controller, "make_engine") else AirSpace(world)
    n = len(world.uavs)
    radii = np.array([u.radius for u in world.uavs])
    speeds = np.array([u.speed for u in world.uavs])
    goals = np.array([u.goal for u in world.uavs], dtype=float)
    masses = np.full(n, UAV_MASS_KG)
    w, h = world.size
    limit = world.max_time if max_time is None else max_time
    max_steps = int(math.ceil(limit / world.dt - 1e-9))

    times = np.zeros(max_steps + 1)
    positions = np.zeros((max_steps + 1, n, 2))
    velocities = np.zeros((max_steps + 1, n, 2))
    active_log = np.zeros((max_steps + 1, n), dtype=bool)
    positions[0] = air.positions
    active_log[0] = air.active
    arrival = np.full(n, np.nan)
    path = np.zeros(n)
    inside = np.ones(n, dtype=bool)
    exits: list[RegionExit] = []

    clock = {"observe": 0.0, "controller": 0.0, "physics": 0.0}
    closest = norm2(air.positions - goals)        # best goal distance so far [m]
    last_progress = np.zeros(n)                    # when each UAV last beat it by PROGRESS_M [s]
    gave_up = False
    step = 0
    while step < max_steps and air.active.any():
        t_obs = _time.perf_counter()
        obs = Observation(time=air.time, dt=world.dt, positions=air.positions.copy(),
                          velocities=air.velocities.copy(), radii=radii, speeds=speeds, masses=masses,
                          goals=goals, active=air.active.copy(), obstacles=world.obstacle_set, size=world.size)
        t0 = _time.perf_counter()
        forces = np.asarray(controller(obs), dtype=float)
        t1 = _time.perf_counter()
        before, flying = obs.positions, obs.active  # copies taken for the observation
        air.step(forces, world.dt)
        t2 = _time.perf_counter()
        clock["observe"] += t0 - t_obs
        clock["controller"] += t1 - t0
        clock["physics"] += t2 - t1
        step += 1
        now = air.positions
        path[flying] += norm2(now[flying] - before[flying])
        in_region = (now[:, 0] >= 0) & (now[:, 0] <= w) & (now[:, 1] >= 0) & (now[:, 1] <= h)
        for i in np.flatnonzero(flying & inside & ~in_region):
            exits.append(RegionExit(air.time, world.uavs[i].name, int(i)))
        inside = np.where(flying, in_region, inside)
        dist = norm2(now - goals)
        arrived = flying & (dist <= world.goal_tolerance)
        for i in np.flatnonzero(arrived):
            arrival[i] = air.time
            air.park(int(i))
        better = dist < closest - PROGRESS_M
        closest = np.where(better, dist, closest)
        last_progress = np.where(better, air.time, last_progress)
        if give_up_after is not None and air.active.any():
            stuck = air.time - last_progress > give_up_after
            late = dist - world.goal_tolerance > speeds * (limit - air.time)
            gave_up = bool((stuck | late)[air.active].all())
        times[step] = air.time
        positions[step] = now
        velocities[step] = air.velocities
        active_log[step] = air.active
        if gave_up:
            break

    flew = np.vstack([active_log[:1], active_log[:step]])  # who flew into each sample
    sep = separation_history(positions[:step + 1], radii, flew, world)
    min_sep = sep.min(axis=0)
    violations = threshold_entries(sep, flew, threshold)
    return Flight(world=world, controller=getattr(controller, "name", type(controller).__name__),
                  times=times[:step + 1], positions=positions[:step + 1],
                  velocities=velocities[:step + 1], active=active_log[:step + 1],
                  arrival_time=arrival, path_length=path,
                  separation_log=sep.min(axis=1),
                  min_separation=np.where(np.isinf(min_sep), np.nan, min_sep),
                  contacts=list(air.contacts), exits=exits, steps=step,
                  wall_seconds=_time.perf_counter() - wall, seed=seed, clock=clock,
                  threshold=float(threshold), threshold_violations=violations, gave_up=gave_up)
