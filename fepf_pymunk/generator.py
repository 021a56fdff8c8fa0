"""Random Monte Carlo worlds (the paper's testing scenario 2, Sec. 4.1.2).

Starts lie in a band along the region's edge and each goal in the band on the opposite
side; obstacles (triangles, rectangles, convex polygons) fill the middle, leave the
bands free and, as the paper asks, set no traps: no obstacle near a goal (GNRON), no
gap between obstacles too narrow to pass (symmetric blocking), no obstacle centred on a
UAV's straight line (the aligned local minimum). Every draw comes from one
``numpy.random.Generator`` seeded by the caller, and the file is written with fixed
decimals, so a seed always gives the same bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fepf_pymunk.geometry import convex_hull
from fepf_pymunk.world import ObstacleSpec, UavSpec, WorldSpec

SPEED_RANGE_MPS = (6.5, 7.5)   # the paper's speeds
RADIUS_RANGE_M = (0.2, 0.6)    # the paper's radii
DIGITS = 3                     # decimals written to the file


@dataclass(frozen=True)
class GeneratorSettings:
    size: float = 300.0              # [m] region side (the paper's 300 m x 300 m)
    band: float = 20.0               # [m] depth of the start/goal band along each edge
    edge_margin: float = 5.0         # [m] starts and goals keep this far from the edge itself
    min_spacing: float = 12.0        # [m] between any two starts, and any two goals
    obstacle_size: tuple[float, float] = (8.0, 24.0)  # [m] obstacle extent (longest side)
    min_obstacle_gap: float = 20.0   # [m] between obstacles: no symmetric blocking
    goal_clearance: float = 25.0     # [m] between an obstacle and any start or goal: no GNRON
    aligned_clearance: float = 4.0   # [m] an obstacle's centre keeps this far off every straight path
    dt: float = 0.05                 # [s]
    max_time: float = 150.0          # [s]
    attempts: int = 20_000           # rejection-sampling budget


def _uavs(n: int, rng: np.random.Generator, s: GeneratorSettings) -> list[UavSpec]:
    lo, hi = s.edge_margin, s.band
    starts, goals, uavs = [], [], []
    for i in range(n):
        for _ in range(s.attempts):
            side = int(rng.integers(4))            # 0 west, 1 east, 2 south, 3 north
            along_start = rng.uniform(s.band, s.size - s.band)
            along_goal = rng.uniform(s.band, s.size - s.band)
            depth_start, depth_goal = rng.uniform(lo, hi), rng.uniform(lo, hi)
            if side < 2:
                x0 = depth_start if side == 0 else s.size - depth_start
                x1 = s.size - depth_goal if side == 0 else depth_goal
                start, goal = (x0, along_start), (x1, along_goal)
            else:
                y0 = depth_start if side == 2 else s.size - depth_start
                y1 = s.size - depth_goal if side == 2 else depth_goal
                start, goal = (along_start, y0), (along_goal, y1)
            start = tuple(round(v, DIGITS) for v in start)
            goal = tuple(round(v, DIGITS) for v in goal)
            if all(math.dist(start, p) >= s.min_spacing for p in starts) and \
               all(math.dist(goal, p) >= s.min_spacing for p in goals) and \
               all(math.dist(start, p) >= s.min_spacing for p in goals) and \
               all(math.dist(goal, p) >= s.min_spacing for p in starts):
                break
        else:
            raise ValueError(f"cannot place {n} UAVs {s.min_spacing:g} m apart in the bands")
        starts.append(start)
        goals.append(goal)
        uavs.append(UavSpec(f"UAV{i + 1}", start, goal, round(float(rng.uniform(*RADIUS_RANGE_M)), DIGITS),
                            round(float(rng.uniform(*SPEED_RANGE_MPS)), DIGITS)))
    return uavs


def _shape(kind: str, center: np.ndarray, extent: float, rng: np.random.Generator) -> np.ndarray:
    if kind == "triangle":
        angles = np.sort(rng.uniform(0, 2 * np.pi, 3))
        while np.max(np.diff(np.concatenate([angles, [angles[0] + 2 * np.pi]]))) > 0.8 * np.pi:
            angles = np.sort(rng.uniform(0, 2 * np.pi, 3))  # reject slivers
        pts = center + 0.5 * extent * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    elif kind == "rectangle":
        w, h = extent, extent * rng.uniform(0.35, 1.0)
        a = rng.uniform(0, np.pi)
        corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        pts = center + corners @ rot.T
    else:  # a convex polygon: the hull of a few points on a jittered circle
        k = int(rng.integers(5, 9))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        radii = 0.5 * extent * rng.uniform(0.7, 1.0, k)
        pts = convex_hull(center + np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1))
    return np.round(pts, DIGITS)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) * ab).sum(axis=1) / (ab * ab).sum(axis=1), 0, 1)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def _obstacles(k: int, uavs: list[UavSpec], rng: np.random.Generator, s: GeneratorSettings) -> list[ObstacleSpec]:
    kinds = ("triangle", "rectangle", "convex")
    placed: list[tuple[np.ndarray, float]] = []   # (points, bounding radius)
    obstacles = []
    starts = np.array([u.start for u in uavs])
    goals = np.array([u.goal for u in uavs])
    ends = np.concatenate([starts, goals])
    inner = s.band + s.goal_clearance
    for n in range(k):
        kind = kinds[n % 3]
        for _ in range(s.attempts):
            extent = rng.uniform(*s.obstacle_size)
            center = rng.uniform(inner, s.size - inner, 2)
            pts = _shape(kind, center, extent, rng)
            centroid = pts.mean(axis=0)
            radius = float(np.linalg.norm(pts - centroid, axis=1).max())
            if np.linalg.norm(ends - centroid, axis=1).min() - radius < s.goal_clearance:
                continue
            if any(np.linalg.norm(centroid - q.mean(axis=0)) - radius - r < s.min_obstacle_gap for q, r in placed):
                continue
            if _segment_distance(centroid, starts, goals).min() < s.aligned_clearance:
                continue
            break
        else:
            raise ValueError(f"cannot place {k} obstacles {s.min_obstacle_gap:g} m apart clear of the UAVs' "
                             "starts, goals and straight paths")
        placed.append((pts, radius))
        obstacles.append(ObstacleSpec(f"{kind}{n + 1}", "polygon", vertices=tuple(map(tuple, pts.tolist()))))
    return obstacles


def generate(n_uavs: int, seed: int, n_obstacles: int = 6, settings: GeneratorSettings | None = None,
             name: str | None = None) -> WorldSpec:
    """A random world; the same arguments always give the same world."""
    s = settings or GeneratorSettings()
    if n_uavs < 1:
        raise ValueError("needs at least one UAV")
    if n_obstacles < 0:
        raise ValueError("the number of obstacles cannot be negative")
    rng = np.random.default_rng(seed)
    uavs = _uavs(n_uavs, rng, s)
    obstacles = _obstacles(n_obstacles, uavs, rng, s)
    return WorldSpec(name or f"random-{n_uavs}uav-seed{seed}", (s.size, s.size), s.dt, s.max_time, 1.0,
                     tuple(uavs), tuple(obstacles))
