"""Symmetric blocking (Sec. 3.2): two static obstacles whose gap a UAV cannot pass safely
are treated as one, the enlarged least-squares ellipse through their enclosing points.

Which obstacle pairs can block is a property of the world, so the ellipses are fitted
once when the controller is built; each step only decides, per UAV, which apply. The
obstacles are what the controllers steer by (``WorldSpec.steering_set``: hulls, or the
convex pieces of the true shapes).

``[world] blocking = "passable"`` (the default of routed worlds; docs/model.md) keeps the
paper's rule but never lets an ellipse close what is open (``passable_pairs``):

- no pair of pieces of one obstacle, and no pair that touches (a gap of at most
  ``TOUCHING_M``): there is no gap to squeeze through, and their ellipse would cover the
  room or courtyard the pieces bound;
- no pair whose ellipse comes closer than the safe gap 2 (r + tau) to a third obstacle
  (or an edge wall) that was at least that far from both: the ellipse would close a
  passage a UAV can fly safely;
- per UAV and step, an ellipse that the UAV's straight line to its goal (its route's next
  point, when routed) meets is not used by that UAV (``ellipse.segment_meets_at``): the
  route already keeps that line clear of the pair's narrow gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from fepf_pymunk.controllers.ellipse import Ellipse, fit_ellipse
from fepf_pymunk.world.obstacles import ObstacleSet
from fepf_pymunk.world.spec import ObstacleSpec, WorldSpec

ELLIPSE_MARGIN = 0.05        # enlarge the enclosing ellipse by 5 % ("slightly greater axes")
ENCLOSING_HALF_ANGLE = math.pi / 4  # points within +-45 deg of the line to the other obstacle are left out
ARC_POINTS = 48              # samples on a circle's enclosing arc
EDGE_SPACING_M = 0.5         # [m] sample spacing along polygon hull edges
TOUCHING_M = 1e-6            # [m] obstacles this close touch: "passable" blocking does not merge them
ELLIPSE_SAMPLES = 256        # points on an ellipse when its distance to a third obstacle is measured


@dataclass(frozen=True)
class BlockingPair:
    first: int       # obstacle index (in the steering set)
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


def hull_gap(specs: Sequence[ObstacleSpec], obstacles: ObstacleSet, k: int, m: int) -> float:
    """Exact distance between two obstacles' steering shapes (0 if they touch or overlap)."""
    a, b = specs[k], specs[m]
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


def _candidates(obstacles: ObstacleSet, max_gap: float) -> list[tuple[int, int]]:
    """Pairs whose enclosing circles come within ``max_gap``, in (k, m) order: a k-d tree
    over the ordinary obstacles, every pair with one of the few large ones (edge walls)."""
    bc, br = obstacles.bound_center, obstacles.bound_radius
    n = len(br)
    if n < 2:
        return []
    large_at = max(float(np.percentile(br, 95)), 1e-9)
    small = np.flatnonzero(br <= large_at)
    large = np.flatnonzero(br > large_at)
    found: set[tuple[int, int]] = set()
    if len(small) > 1:
        tree = cKDTree(bc[small])
        for p, q in tree.query_pairs(2 * large_at + max_gap, output_type="ndarray"):
            found.add((int(min(small[p], small[q])), int(max(small[p], small[q]))))
    for k in large.tolist():
        for m in range(n):
            if m != k:
                found.add((min(k, m), max(k, m)))
    return sorted((k, m) for k, m in found if np.linalg.norm(bc[k] - bc[m]) - br[k] - br[m] < max_gap)


def blocking_pairs(world: WorldSpec, max_gap: float) -> tuple[BlockingPair, ...]:
    """Every pair of steering obstacles closer than ``max_gap``, with its merged ellipse
    (with ``world.blocking == "passable"``, only those ``passable_pairs`` keeps)."""
    specs, obstacles = world.steering_specs, world.steering_set
    pairs = []
    passable = world.blocking == "passable"
    parent = obstacles.parent
    for k, m in _candidates(obstacles, max_gap):
        if passable and parent is not None and parent[k] == parent[m]:
            continue
        gap = hull_gap(specs, obstacles, k, m)
        if gap >= max_gap or (passable and gap <= TOUCHING_M):
            continue
        pair = BlockingPair(k, m, gap, merge(specs[k], specs[m]))
        if passable and closes_passage(pair, specs, obstacles, max_gap):
            continue
        pairs.append(pair)
    return tuple(pairs)


def closes_passage(pair: BlockingPair, specs: Sequence[ObstacleSpec], obstacles: ObstacleSet,
                   safe_gap: float) -> bool:
    """Whether the pair's ellipse comes within ``safe_gap`` of an obstacle that was at
    least ``safe_gap`` from both of the pair's: it would close a passage that is open."""
    e = pair.ellipse
    ring = e.boundary(ELLIPSE_SAMPLES)
    reach = e.semi_major + safe_gap
    near = obstacles.bound_tree.query_ball_point(e.center, reach + float(obstacles.bound_radius.max()))
    for z in sorted(near):
        if z in (pair.first, pair.second):
            continue
        if obstacles.bound_radius[z] + reach < np.hypot(*(obstacles.bound_center[z] - e.center)):
            continue
        if min(hull_gap(specs, obstacles, pair.first, z), hull_gap(specs, obstacles, pair.second, z)) < safe_gap:
            continue   # already closer than the safe gap to the pair: no open passage there
        d, _ = obstacles.surface_pairs(ring, np.full(len(ring), z), hull=True)
        inside = e.radial(_boundary(specs[z])[0]).min() < 1.0
        if inside or float(d.min()) < safe_gap:
            return True
    return False
