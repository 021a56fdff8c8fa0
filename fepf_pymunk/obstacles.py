"""Static obstacle geometry in array form: true outlines for physics and metrics, convex
hulls for the controllers (the paper steers by quickhull hulls, Sec. 4.1.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from fepf_pymunk.geometry import PolygonBatch

if TYPE_CHECKING:
    from fepf_pymunk.world import ObstacleSpec


@dataclass(frozen=True)
class ObstacleSet:
    """All static obstacles of a world; index k is the obstacle's place in the world file."""

    names: tuple[str, ...]
    circle_index: np.ndarray    # (C,) obstacle index of each circle
    circle_center: np.ndarray   # (C, 2) [m]
    circle_radius: np.ndarray   # (C,) [m]
    polygon_index: np.ndarray   # (P,) obstacle index of each polygon / point cloud
    outlines: PolygonBatch      # true shapes (concave allowed)
    hulls: PolygonBatch         # their convex hulls
    bound_center: np.ndarray    # (K, 2) centre of a circle enclosing each obstacle [m]
    bound_radius: np.ndarray    # (K,) its radius [m]

    @classmethod
    def from_specs(cls, specs: Sequence["ObstacleSpec"]) -> "ObstacleSet":
        circles = [k for k, s in enumerate(specs) if s.kind == "circle"]
        polys = [k for k, s in enumerate(specs) if s.kind != "circle"]
        bc = np.zeros((len(specs), 2))
        br = np.zeros(len(specs))
        for k, s in enumerate(specs):
            if s.kind == "circle":
                bc[k], br[k] = s.center, s.radius
            else:
                hull = s.hull()
                bc[k] = hull.mean(axis=0)
                br[k] = np.max(np.linalg.norm(hull - bc[k], axis=1))
        return cls(
            names=tuple(s.name for s in specs),
            circle_index=np.array(circles, dtype=int),
            circle_center=np.array([specs[k].center for k in circles], dtype=float).reshape(-1, 2),
            circle_radius=np.array([specs[k].radius for k in circles], dtype=float),
            polygon_index=np.array(polys, dtype=int),
            outlines=PolygonBatch.of([specs[k].outline() for k in polys]),
            hulls=PolygonBatch.of([specs[k].hull() for k in polys]),
            bound_center=bc,
            bound_radius=br,
        )

    def __len__(self) -> int:
        return len(self.names)

    def surface(self, points: np.ndarray, *, hull: bool) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance from each point (N, 2) to each obstacle's surface (negative
        inside) and the nearest surface point: (N, K) and (N, K, 2)."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        n, k = len(points), len(self)
        dist = np.empty((n, k))
        near = np.empty((n, k, 2))
        if len(self.circle_index):
            rel = points[:, None, :] - self.circle_center[None]
            norm = np.linalg.norm(rel, axis=2)
            unit = rel / np.where(norm > 0, norm, 1.0)[..., None]
            unit[norm == 0] = (1.0, 0.0)
            dist[:, self.circle_index] = norm - self.circle_radius
            near[:, self.circle_index] = self.circle_center + self.circle_radius[:, None] * unit
        if len(self.polygon_index):
            d, p = (self.hulls if hull else self.outlines).surface(points)
            dist[:, self.polygon_index] = d
            near[:, self.polygon_index] = p
        return dist, near

    def clearance(self, points: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Surface-to-surface gap between UAV discs and the true obstacle shapes, never
        negative (an overlap is a contact, counted separately): (N, K) [m]."""
        dist, _ = self.surface(points, hull=False)
        return np.maximum(dist - np.asarray(radii, dtype=float)[:, None], 0.0)
