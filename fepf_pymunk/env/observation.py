"""What a learning agent sees (docs/environment.md), from the loop's ``Observation``: the
relative goal (the route's next point in a routed world), its own velocity, the k nearest
flying UAVs' relative positions and velocities, and range readings on a ring of rays
against the obstacles' true shapes and the region's walls. Each part divided by a named
scale, so that every entry is within [-1, 1] (the ``Box``'s bounds)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from fepf_pymunk.simulation.step import Observation
from fepf_pymunk.world.obstacles import ObstacleSet

NEIGHBOURS = 4        # k nearest UAVs seen
RAYS = 16             # range readings on a ring
RAY_RANGE_M = 30.0    # [m] a ray's reach (a reading of 1: nothing within it)
GOAL_SCALE_M = 10.0   # [m] the relative goal: its direction beyond this distance, scaled down within it


@dataclass(frozen=True)
class ObservationSpec:
    """The layout of one agent's observation vector."""

    neighbours: int = NEIGHBOURS
    rays: int = RAYS
    ray_range: float = RAY_RANGE_M
    goal_scale: float = GOAL_SCALE_M

    @property
    def size(self) -> int:
        return 2 + 2 + 2 + 4 * self.neighbours + self.rays   # next point, goal, velocity, neighbours, rays


class Rays:
    """Ray casting against one world's obstacles (circles and the edges of the true shapes)
    and its region, every agent and ray at once (numpy)."""

    def __init__(self, obstacles: ObstacleSet, size: tuple[float, float], spec: ObservationSpec,
                 goals: np.ndarray | None = None):
        """``goals`` (N, 2): the UAVs' final goals (the world's), seen beside the route's
        next point (None: the observation's goals are the final ones)."""
        self.spec = spec
        self.goals = None if goals is None else np.ascontiguousarray(goals, dtype=float)
        angles = 2 * math.pi * np.arange(spec.rays) / spec.rays
        self.directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)   # (R, 2)
        self.centres, self.radii = obstacles.circle_center.reshape(-1, 2), obstacles.circle_radius.reshape(-1)
        a, b = obstacles.outlines.a.reshape(-1, 2), obstacles.outlines.b.reshape(-1, 2)
        keep = np.hypot(*(b - a).T) > 0   # the padded edges' repeats are points
        w, h = size
        walls = np.array([[[0, 0], [w, 0]], [[w, 0], [w, h]], [[w, h], [0, h]], [[0, h], [0, 0]]], dtype=float)
        self.a = np.concatenate([a[keep], walls[:, 0]])
        self.b = np.concatenate([b[keep], walls[:, 1]])

    def cast(self, origins: np.ndarray) -> np.ndarray:
        """(N, R) distance [m] along each ray to the first surface, at most the range (the
        observation kernel's own ray, ``_ray``, against every segment and circle)."""
        out = np.empty((len(origins), len(self.directions)))
        _cast(np.ascontiguousarray(origins, dtype=float), self.directions, self.a, self.b, self.centres, self.radii,
              float(self.spec.ray_range), out)
        return out


def observe_agents(obs: Observation, rays: Rays, spec: ObservationSpec) -> np.ndarray:
    """(N, size) float32: every agent's observation vector, in [-1, 1] (one compiled call)."""
    n = len(obs.positions)
    out = np.zeros((n, spec.size))
    _observe(np.ascontiguousarray(obs.positions, dtype=float), np.ascontiguousarray(obs.velocities, dtype=float),
             np.ascontiguousarray(obs.goals, dtype=float),
             np.ascontiguousarray(obs.goals if rays.goals is None else rays.goals, dtype=float),
             np.ascontiguousarray(obs.speeds, dtype=float),
             np.ascontiguousarray(obs.active), float(obs.sensing_range), rays.directions, rays.a, rays.b,
             rays.centres, rays.radii, spec.neighbours, float(spec.ray_range), float(spec.goal_scale), out,
             np.zeros(len(rays.a), dtype=np.int64), np.zeros(len(rays.centres), dtype=np.int64), np.zeros(n))
    return out.astype(np.float32)


@njit(cache=True, _nrt=False)
def _clip(x):
    return min(1.0, max(-1.0, x))


@njit(cache=True, _nrt=False)
def _ray(ox, oy, dx, dy, seg_a, seg_b, centres, radii, ray_range, segs, n_segs, circs, n_circs):
    """The distance along one ray to the first segment or circle (of those listed in
    ``segs[:n_segs]``, ``circs[:n_circs]``), at most ``ray_range``."""
    best = ray_range
    for q in range(n_segs):
        s = segs[q]
        ex, ey = seg_b[s, 0] - seg_a[s, 0], seg_b[s, 1] - seg_a[s, 1]
        den = dx * ey - dy * ex
        if abs(den) <= 1e-12:
            continue
        qx, qy = seg_a[s, 0] - ox, seg_a[s, 1] - oy
        t = (qx * ey - qy * ex) / den
        u = (qx * dy - qy * dx) / den
        if t >= 0.0 and 0.0 <= u <= 1.0 and t < best:
            best = t
    for q in range(n_circs):
        c = circs[q]
        px, py = ox - centres[c, 0], oy - centres[c, 1]
        b = px * dx + py * dy
        disc = b * b - (px * px + py * py - radii[c] * radii[c])
        if disc < 0.0:
            continue
        root = math.sqrt(disc)
        t = -b - root if -b - root >= 0.0 else -b + root
        if t >= 0.0 and t < best:
            best = t
    return best


@njit(cache=True)
def _cast(origins, dirs, seg_a, seg_b, centres, radii, ray_range, out):
    segs, circs = np.arange(seg_a.shape[0]), np.arange(centres.shape[0])
    for i in range(origins.shape[0]):
        for r in range(dirs.shape[0]):
            out[i, r] = _ray(origins[i, 0], origins[i, 1], dirs[r, 0], dirs[r, 1], seg_a, seg_b, centres, radii,
                             ray_range, segs, len(segs), circs, len(circs))


@njit(cache=True, _nrt=False)
def _observe(pos, vel, goals, finals, speeds, active, sensing_range, dirs, seg_a, seg_b, centres, radii, k, ray_range,
             goal_scale, out, segs, circs, dist2):
    """Each agent's row of ``out``: goal, velocity, the k nearest flying UAVs (nearest
    first; the rest zeros), the rays' ranges, each in [-1, 1]."""
    n = pos.shape[0]
    for i in range(n):
        sp = max(speeds[i], 1e-9)
        gx, gy = goals[i, 0] - pos[i, 0], goals[i, 1] - pos[i, 1]
        reach = max(math.hypot(gx, gy), goal_scale)   # a unit vector far away, shrinking to 0 at the goal
        out[i, 0], out[i, 1] = _clip(gx / reach), _clip(gy / reach)
        fx, fy = finals[i, 0] - pos[i, 0], finals[i, 1] - pos[i, 1]
        reach = max(math.hypot(fx, fy), goal_scale)
        out[i, 2], out[i, 3] = _clip(fx / reach), _clip(fy / reach)
        out[i, 4], out[i, 5] = _clip(vel[i, 0] / sp), _clip(vel[i, 1] / sp)
        col = 6
        limit = sensing_range * sensing_range if sensing_range < np.inf else np.inf
        for j in range(n):   # squared distances to the others it sees (inf: not flying, itself, out of range)
            d2 = (pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2
            dist2[j] = d2 if j != i and active[j] and d2 <= limit else np.inf
        last_d, last_j = -1.0, -1
        for q in range(k):   # the q-th nearest: the smallest (distance, index) after the previous one's
            best_d, best_j = np.inf, -1
            for j in range(n):
                d = dist2[j]
                if d == np.inf:
                    continue
                after = d > last_d or (d == last_d and j > last_j)
                if after and (d < best_d or (d == best_d and j < best_j)):
                    best_d, best_j = d, j
            if best_j >= 0:
                out[i, col] = _clip((pos[best_j, 0] - pos[i, 0]) / ray_range)
                out[i, col + 1] = _clip((pos[best_j, 1] - pos[i, 1]) / ray_range)
                out[i, col + 2] = _clip((vel[best_j, 0] - vel[i, 0]) / (2.0 * sp))
                out[i, col + 3] = _clip((vel[best_j, 1] - vel[i, 1]) / (2.0 * sp))
                last_d, last_j = best_d, best_j
            col += 4
        n_segs = 0   # the segments and circles a ray of this agent can reach: their boxes within the range
        for s in range(seg_a.shape[0]):
            gx = max(min(seg_a[s, 0], seg_b[s, 0]) - pos[i, 0], 0.0, pos[i, 0] - max(seg_a[s, 0], seg_b[s, 0]))
            gy = max(min(seg_a[s, 1], seg_b[s, 1]) - pos[i, 1], 0.0, pos[i, 1] - max(seg_a[s, 1], seg_b[s, 1]))
            if gx * gx + gy * gy <= ray_range * ray_range:
                segs[n_segs] = s
                n_segs += 1
        n_circs = 0
        for c in range(centres.shape[0]):
            if math.hypot(pos[i, 0] - centres[c, 0], pos[i, 1] - centres[c, 1]) - radii[c] <= ray_range:
                circs[n_circs] = c
                n_circs += 1
        for r in range(dirs.shape[0]):
            out[i, col + r] = _ray(pos[i, 0], pos[i, 1], dirs[r, 0], dirs[r, 1], seg_a, seg_b, centres, radii,
                                   ray_range, segs, n_segs, circs, n_circs) / ray_range


__all__ = ["NEIGHBOURS", "RAYS", "RAY_RANGE_M", "ObservationSpec", "Rays", "observe_agents"]
