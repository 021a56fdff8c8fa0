"""Planar geometry for obstacles: hulls, validity checks, triangulation and batched distances.

Everything a step needs (distances from all UAVs to all obstacles) is one numpy
expression over padded edge arrays; the per-polygon Python work happens once, when
a world is built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

EPS = 1e-9  # [m] coordinates closer than this are the same point


def norm2(v: np.ndarray) -> np.ndarray:
    """Length of 2-D vectors along the last axis (hypot: faster than linalg.norm on small arrays)."""
    return np.hypot(v[..., 0], v[..., 1])


def signed_area(poly: np.ndarray) -> float:
    """Shoelace area: positive for counter-clockwise vertices."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def ccw(poly: np.ndarray) -> np.ndarray:
    """The same polygon with counter-clockwise winding."""
    poly = np.asarray(poly, dtype=float)
    return poly if signed_area(poly) > 0 else poly[::-1].copy()


def dedupe_consecutive(poly: np.ndarray) -> np.ndarray:
    """Drop vertices equal to their predecessor (and a closing vertex equal to the first)."""
    poly = np.asarray(poly, dtype=float)
    keep = np.linalg.norm(poly - np.roll(poly, 1, axis=0), axis=1) > EPS
    if not keep.any():
        return poly[:1]
    return poly[keep]


def distinct_count(points: np.ndarray) -> int:
    return len(np.unique(np.round(np.asarray(points, dtype=float) / EPS) * EPS, axis=0))


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull by Qhull's quickhull; raises ValueError when degenerate."""
    points = np.asarray(points, dtype=float)
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError) as exc:
        raise ValueError("the points are collinear or too few to enclose an area") from exc
    return points[hull.vertices]  # Qhull gives 2-D hull vertices counter-clockwise


def _orient(a, b, c) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment(a, b, p) -> bool:
    return (min(a[0], b[0]) - EPS <= p[0] <= max(a[0], b[0]) + EPS
            and min(a[1], b[1]) - EPS <= p[1] <= max(a[1], b[1]) + EPS)


def segments_intersect(a, b, c, d) -> bool:
    """Closed segments ab and cd share at least one point."""
    o1, o2, o3, o4 = _orient(a, b, c), _orient(a, b, d), _orient(c, d, a), _orient(c, d, b)
    if ((o1 > EPS and o2 < -EPS) or (o1 < -EPS and o2 > EPS)) and \
       ((o3 > EPS and o4 < -EPS) or (o3 < -EPS and o4 > EPS)):
        return True
    return ((abs(o1) <= EPS and _on_segment(a, b, c)) or (abs(o2) <= EPS and _on_segment(a, b, d))
            or (abs(o3) <= EPS and _on_segment(c, d, a)) or (abs(o4) <= EPS and _on_segment(c, d, b)))


def self_intersection(poly: np.ndarray) -> tuple[int, int] | None:
    """Indices of the first two non-adjacent edges that touch, or None for a simple polygon.

    Runs once per polygon when a world is loaded, so a plain double loop is fine.
    """
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue
            if segments_intersect(a, b, poly[j], poly[(j + 1) % n]):
                return i, j
    return None


def triangulate(poly: np.ndarray) -> list[np.ndarray]:
    """Ear-clipping triangulation of a simple polygon into counter-clockwise triangles.

    Exact (no tolerance), so the physics keeps the polygon's true shape, concave or not.
    """
    poly = ccw(dedupe_consecutive(poly))
    idx = list(range(len(poly)))
    triangles: list[np.ndarray] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(poly) ** 2:
        guard += 1
        n = len(idx)
        for k in range(n):
            i0, i1, i2 = idx[(k - 1) % n], idx[k], idx[(k + 1) % n]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if _orient(a, b, c) <= EPS:  # reflex or flat corner: not an ear
                continue
            others = [poly[j] for j in idx if j not in (i0, i1, i2)]
            if any(_orient(a, b, p) >= -EPS and _orient(b, c, p) >= -EPS and _orient(c, a, p) >= -EPS
                   for p in others):
                continue
            triangles.append(np.array([a, b, c]))
            del idx[k]
            break
        else:  # only flat corners left: drop one collinear vertex
            for k in range(n):
                if abs(_orient(poly[idx[(k - 1) % n]], poly[idx[k]], poly[idx[(k + 1) % n]])) <= EPS:
                    del idx[k]
                    break
            else:
                raise ValueError("polygon could not be triangulated")
    if len(idx) == 3 and abs(_orient(*poly[idx])) > EPS:
        triangles.append(poly[idx].copy())
    return triangles


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to each segment and the nearest point on it.

    points (..., 2) broadcast against segments a, b (..., 2); degenerate segments
    (a == b) are points.
    """
    ab = b - a
    ap = points - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", ap, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    nearest = a + t[..., None] * ab
    return norm2(points - nearest), nearest


@dataclass(frozen=True)
class PolygonBatch:
    """Polygons padded to one edge count so distances to all of them are one array operation.

    Padding edges are zero-length at a real vertex: they add no crossings and no new
    nearest point.
    """

    a: np.ndarray  # (P, E, 2) edge start points [m]
    b: np.ndarray  # (P, E, 2) edge end points [m]

    @classmethod
    def of(cls, polygons: list[np.ndarray]) -> "PolygonBatch":
        emax = max((len(p) for p in polygons), default=0)
        a = np.zeros((len(polygons), emax, 2))
        b = np.zeros((len(polygons), emax, 2))
        for k, poly in enumerate(polygons):
            n = len(poly)
            a[k, :n] = poly
            b[k, :n] = np.roll(poly, -1, axis=0)
            a[k, n:] = poly[-1]
            b[k, n:] = poly[-1]
        return cls(a, b)

    def __len__(self) -> int:
        return len(self.a)

    def surface(self, points: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (negative inside) from each point (M, 2) to polygon ``rows[m]``
        and the nearest boundary point: (M,) and (M, 2)."""
        a, b = self.a[rows], self.b[rows]                      # (M, E, 2)
        dist, nearest = segment_distance(points[:, None, :], a, b)
        k = np.argmin(dist, axis=1)
        m = np.arange(len(points))
        d, near = dist[m, k], nearest[m, k]
        ay, by = a[..., 1], b[..., 1]
        px, py = points[:, None, 0], points[:, None, 1]
        straddle = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[..., 0] + (py - ay) * (b[..., 0] - a[..., 0]) / (by - ay)
        inside = (np.count_nonzero(straddle & (px < x_cross), axis=1) % 2) == 1
        return np.where(inside, -d, d), near
