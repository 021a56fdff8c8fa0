"""Independent numpy definitions of the distances the compiled geometry computes
(geometry.hull_surface_at, ellipse.nearest_at): the tests' check of the one definition the
package uses. Broadcast over every edge, no pruning, no shortcut."""

from __future__ import annotations

import numpy as np

from reference import segment_distance


def hull_surface(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (negative inside, by ray crossings) from each point (M, 2) to the
    polygon of edges a[e] -> b[e] (E, 2), and the first nearest boundary point."""
    dist, nearest = segment_distance(points[:, None, :], a[None], b[None])
    k = np.argmin(dist, axis=1)
    m = np.arange(len(points))
    d, near = dist[m, k], nearest[m, k]
    ay, by = a[None, :, 1], b[None, :, 1]
    px, py = points[:, None, 0], points[:, None, 1]
    straddle = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (py - ay) * (b[None, :, 0] - a[None, :, 0]) / (by - ay)
    inside = (np.count_nonzero(straddle & (px < x_cross), axis=1) % 2) == 1
    return np.where(inside, -d, d), near
