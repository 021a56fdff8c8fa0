"""Ellipses for symmetric blocking (Sec. 3.2): a direct least-squares fit, enlargement to
enclose, and the nearest point on the curve for a whole batch of points."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

NEAREST_ITERATIONS = 4  # fixed-point steps of nearest_at: a few give near machine precision


@dataclass(frozen=True)
class Ellipse:
    center: tuple[float, float]  # [m]
    semi_major: float            # [m]
    semi_minor: float            # [m]
    angle: float                 # direction of the major axis [rad]

    def local(self, points: np.ndarray) -> np.ndarray:
        """Points in the ellipse's frame (major axis along x)."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        d = np.asarray(points, dtype=float) - np.asarray(self.center)
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)

    def world(self, local: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.angle), np.sin(self.angle)
        return np.stack([c * local[..., 0] - s * local[..., 1], s * local[..., 0] + c * local[..., 1]],
                        axis=-1) + np.asarray(self.center)

    def radial(self, points: np.ndarray) -> np.ndarray:
        """sqrt((x/a)^2 + (y/b)^2) in the ellipse frame: < 1 inside, 1 on the curve."""
        q = self.local(points)
        return np.hypot(q[..., 0] / self.semi_major, q[..., 1] / self.semi_minor)

    def scaled(self, factor: float) -> "Ellipse":
        return Ellipse(self.center, self.semi_major * factor, self.semi_minor * factor, self.angle)

    def enclosing(self, points: np.ndarray, margin: float) -> "Ellipse":
        """The same ellipse, enlarged so every point is inside, then by ``margin`` more."""
        return self.scaled(max(1.0, float(self.radial(points).max())) * (1.0 + margin))

    def boundary(self, n: int = 64) -> np.ndarray:
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return self.world(np.stack([self.semi_major * np.cos(t), self.semi_minor * np.sin(t)], axis=-1))

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (negative inside) and nearest point on the ellipse for each point
        (M, 2): ``nearest_at`` for each."""
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        dist, near = np.empty(len(pts)), np.empty((len(pts), 2))
        _nearest_many(pts, float(self.center[0]), float(self.center[1]), float(self.semi_major),
                      float(self.semi_minor), float(np.cos(self.angle)), float(np.sin(self.angle)), dist, near)
        shape = np.shape(points)[:-1]
        return dist.reshape(shape), near.reshape(shape + (2,))


@njit(cache=True, _nrt=False)
def nearest_at(px0, py0, cx, cy, a, b, c, s):
    """Signed distance (negative inside) from (px0, py0) to the ellipse of centre (cx, cy),
    semi-axes a, b and major axis along (c, s), and the nearest point on it (world frame).

    The trigonometry-free fixed-point iteration on the first quadrant (after Chatfield's
    "A simple method for distance to ellipse"): each step moves the parameter along the
    local evolute. Cubes as products, not pow (libm-free)."""
    dx, dy = px0 - cx, py0 - cy
    q0 = c * dx + s * dy
    q1 = -s * dx + c * dy
    px, py = abs(q0), abs(q1)
    tx = math.sqrt(0.5)
    ty = math.sqrt(0.5)
    for _ in range(NEAREST_ITERATIONS):
        x, y = a * tx, b * ty
        ex = (a * a - b * b) * (tx * tx * tx) / a
        ey = (b * b - a * a) * (ty * ty * ty) / b
        rx, ry = x - ex, y - ey
        qx, qy = px - ex, py - ey
        r = math.hypot(rx, ry)
        qn = max(math.hypot(qx, qy), 1e-300)
        tx = min(max((qx * r / qn + ex) / a, 0.0), 1.0)
        ty = min(max((qy * r / qn + ey) / b, 0.0), 1.0)
        t = max(math.hypot(tx, ty), 1e-300)
        tx, ty = tx / t, ty / t
    n0 = math.copysign(a * tx, q0)
    n1 = math.copysign(b * ty, q1)
    dist = math.hypot(q0 - n0, q1 - n1)
    if math.hypot(q0 / a, q1 / b) < 1.0:
        dist = -dist
    return dist, c * n0 - s * n1 + cx, s * n0 + c * n1 + cy


@njit(cache=True, _nrt=False)
def segment_meets_at(px, py, qx, qy, cx, cy, a, b, c, s):
    """Whether the segment p-q meets the filled ellipse (centre, semi-axes a, b, major
    axis along (c, s)): in the frame where the ellipse is the unit disc, the segment's
    nearest point to the centre is inside it."""
    x0, y0 = (c * (px - cx) + s * (py - cy)) / a, (-s * (px - cx) + c * (py - cy)) / b
    x1, y1 = (c * (qx - cx) + s * (qy - cy)) / a, (-s * (qx - cx) + c * (qy - cy)) / b
    dx, dy = x1 - x0, y1 - y0
    denom = dx * dx + dy * dy
    t = -(x0 * dx + y0 * dy) / denom if denom > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    ex, ey = x0 + t * dx, y0 + t * dy
    return ex * ex + ey * ey < 1.0


@njit(cache=True)
def _nearest_many(points, cx, cy, a, b, c, s, dist, near):
    for m in range(points.shape[0]):
        dist[m], near[m, 0], near[m, 1] = nearest_at(points[m, 0], points[m, 1], cx, cy, a, b, c, s)


def fit_ellipse(points: np.ndarray) -> Ellipse:
    """Direct least-squares ellipse fit (Fitzgibbon et al., numerically stable form of
    Halir & Flusser, 1998). Falls back to the points' covariance ellipse when the
    points do not determine an ellipse (too few, or all on a line or a hyperbola)."""
    pts = np.asarray(points, dtype=float)
    mean = pts.mean(axis=0)
    scale = max(float(np.abs(pts - mean).max()), 1e-12)
    x, y = ((pts - mean) / scale).T  # centred and scaled for conditioning
    try:
        if len(pts) < 5:
            raise np.linalg.LinAlgError
        d1 = np.stack([x * x, x * y, y * y], axis=1)
        d2 = np.stack([x, y, np.ones_like(x)], axis=1)
        s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
        t = -np.linalg.solve(s3, s2.T)
        m = s1 + s2 @ t
        m = np.array([m[2] / 2.0, -m[1], m[0] / 2.0])  # C1^-1 M
        evals, evecs = np.linalg.eig(m)
        evecs = np.real(evecs)
        cond = 4 * evecs[0] * evecs[2] - evecs[1] ** 2
        ok = np.flatnonzero(cond > 0)
        if len(ok) != 1:
            raise np.linalg.LinAlgError
        a1 = evecs[:, ok[0]]
        conic = np.concatenate([a1, t @ a1])
        ellipse = _conic_to_ellipse(conic)
    except (np.linalg.LinAlgError, ValueError):
        ellipse = _covariance_ellipse(np.stack([x, y], axis=1))
    cx, cy = ellipse.center
    return Ellipse((float(mean[0] + scale * cx), float(mean[1] + scale * cy)),
                   scale * ellipse.semi_major, scale * ellipse.semi_minor, ellipse.angle)


def _conic_to_ellipse(conic: np.ndarray) -> Ellipse:
    A, B, C, D, E, F = conic
    q = np.array([[A, B / 2], [B / 2, C]])
    center = np.linalg.solve(2 * q, [-D, -E])
    f0 = F + 0.5 * (D * center[0] + E * center[1])  # the conic's value at its centre
    evals, evecs = np.linalg.eigh(q)
    axes2 = -f0 / evals
    if np.any(axes2 <= 0) or not np.all(np.isfinite(axes2)):
        raise ValueError("not an ellipse")
    order = np.argsort(axes2)[::-1]  # major first
    major = evecs[:, order[0]]
    return Ellipse((float(center[0]), float(center[1])), float(np.sqrt(axes2[order[0]])),
                   float(np.sqrt(axes2[order[1]])), float(np.arctan2(major[1], major[0]) % np.pi))


def _covariance_ellipse(pts: np.ndarray) -> Ellipse:
    center = pts.mean(axis=0)
    evals, evecs = np.linalg.eigh(np.cov((pts - center).T) + 1e-12 * np.eye(2))
    major = evecs[:, 1]
    # a uniform ring of radius r has variance r^2 / 2 along each axis
    return Ellipse((float(center[0]), float(center[1])), float(np.sqrt(2 * evals[1])),
                   float(np.sqrt(2 * max(evals[0], 1e-12))), float(np.arctan2(major[1], major[0]) % np.pi))
