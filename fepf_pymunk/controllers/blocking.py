"""Symmetric blocking (Sec. 3.2): two static obstacles whose gap a UAV cannot pass safely
are treated as one, the enlarged least-squares ellipse through their enclosing points.

Which obstacle pairs can block is a property of the world, so the ellipses are fitted
once when the controller is built; each step only decides, per UAV, which apply.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from fepf_pymunk.ellipse import Ellipse, fit_ellipse
from fepf_pymunk.world import ObstacleSpec, WorldSpec

ELLIPSE_MARGIN = 0.05        # enlarge the enclosing ellipse by 5 % ("slightly greater axes")
ENCLOSING_HALF_ANGLE = math.pi / 4  # points within +-45 deg of the line to the other obstacle are left out
ARC_POINTS = 48              # samples on a circle's enclosing arc
EDGE_SPACING_M = 0.5         # [m] sample spacing along polygon hull edges


@dataclass(frozen=True)
class BlockingPair:
    first: int       # obstacle index
    second: int      # obstacle index
    gap: float       # [m] smallest distance between their hulls
    ellipse: Ellipse


def _boundary(spec: ObstacleSpec) -> tuple[np.ndarray, np.ndarray]:
    """Sample points on the steering shape's boundary and the obstacle's centre."""
    return spec.boundary(ARC_POINTS, EDGE_SPACING_M)


def enclosing_points(a: ObstacleSpec, b: ObstacleSpec) -> np.ndarray:
    """The points of both outlines that face away from each other: on each obstacle, those
    outside +-pi/4 of the line joining the centres (the arcs from pi/4 to 7 pi/4)."""
    pa, ca = _boundary(a)
    pb, cb = _boundary(b)
    out = []
    for pts, c, other in ((pa, ca, cb), (pb, cb, ca)):
        toward = (other - c) / np.linalg.norm(other - c)
        rel = pts - c
        cos = rel @ toward / np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
        out.append(pts[cos < math.cos(ENCLOSING_HALF_ANGLE)])
    return np.concatenate(out)


def hull_gap(world: WorldSpec, k: int, m: int) -> float:
    """Exact distance between two obstacles' convex hulls (0 if they touch or overlap)."""
    obstacles = world.obstacle_set
    a, b = world.obstacles[k], world.obstacles[m]
    da, db = a.disc(), b.disc()
    if da is not None and db is not None:
        return max(0.0, math.dist(da[0], db[0]) - da[1] - db[1])
    if da is not None or db is not None:
        (center, radius), j = (da, m) if da is not None else (db, k)  # type: ignore[misc]
        d, _ = obstacles.surface_pairs(np.array([center]), np.array([j]), hull=True)
        return max(0.0, float(d[0]) - radius)
    va, vb = a.hull(), b.hull()
    d1, _ = obstacles.surface_pairs(va, np.full(len(va), m), hull=True)
    d2, _ = obstacles.surface_pairs(vb, np.full(len(vb), k), hull=True)
    return max(0.0, float(min(d1.min(), d2.min())))


def merge(a: ObstacleSpec, b: ObstacleSpec, margin: float = ELLIPSE_MARGIN) -> Ellipse:
    """Fit the ellipse to the enclosing points, then enlarge it to enclose both outlines."""
    everything = np.concatenate([_boundary(a)[0], _boundary(b)[0]])
    return fit_ellipse(enclosing_points(a, b)).enclosing(everything, margin)


def blocking_pairs(world: WorldSpec, max_gap: float) -> tuple[BlockingPair, ...]:
    """Every pair of static obstacles closer than ``max_gap``, with its merged ellipse."""
    pairs = []
    for k, m in itertools.combinations(range(len(world.obstacles)), 2):
        bc, br = world.obstacle_set.bound_center, world.obstacle_set.bound_radius
        if np.linalg.norm(bc[k] - bc[m]) - br[k] - br[m] >= max_gap:
            continue  # cheap reject by enclosing circles
        gap = hull_gap(world, k, m)
        if gap < max_gap:
            pairs.append(BlockingPair(k, m, gap, merge(world.obstacles[k], world.obstacles[m])))
    return tuple(pairs)
