"""Plain references the package's fast paths are tested against (not shipped: the package
never needs them)."""

from __future__ import annotations

import numpy as np
import pymunk.batch as batch

from fepf_pymunk.simulation.air import gust_at
from fepf_pymunk.world.geometry import norm2, segments_intersect
from fepf_pymunk.world.spec import WorldSpec


def self_intersection_all_pairs(poly: np.ndarray) -> tuple[int, int] | None:
    """The plain double loop geometry.self_intersection replaces."""
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue
            if segments_intersect(a, b, poly[j], poly[(j + 1) % n]):
                return i, j
    return None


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


def centre_distances(positions: np.ndarray, active: np.ndarray, world: WorldSpec) -> np.ndarray:
    """The threshold's distance under the centre reading, densely: per flying UAV the
    smallest centre-to-centre distance to another flying UAV or centre-to-surface distance
    to an obstacle (+inf for a UAV not flying). (N,) from positions (N, 2)."""
    idx = np.flatnonzero(active)
    out = np.full(len(positions), np.inf)
    if len(idx):
        q = positions[idx]
        best = np.full(len(idx), np.inf)
        if len(idx) > 1:
            d = np.hypot(q[:, None, 0] - q[None, :, 0], q[:, None, 1] - q[None, :, 1])
            np.fill_diagonal(d, np.inf)
            best = d.min(axis=1)
        if len(world.obstacle_set):
            surf, _ = world.obstacle_set.surface(q, hull=False)
            best = np.minimum(best, surf.min(axis=1))
        out[idx] = best
    return out


def check_member_order(air) -> None:
    """Raise if pymunk's body order is not the airspace's mirrored member order."""
    buf = batch.Buffer()
    batch.get_space_bodies(air.space, batch.BodyFields.BODY_ID, buf)
    ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).astype(np.uint64).tolist()
    if ids != [air.bodies[i].id for i in air.members] + [air.space.static_body.id]:
        raise RuntimeError("pymunk's body order is not the mirrored member order")


def gust_velocity(air, positions: np.ndarray, time: float) -> np.ndarray:
    """The gusts' air velocity at each position (N, 2) [m/s] at ``time`` [s]."""
    out = np.zeros((len(positions), 2))
    for m in range(len(positions)):
        out[m, 0], out[m, 1] = gust_at(positions[m, 0], positions[m, 1], time, air._gusts)
    return out


def peak_time(gust, point, size) -> float:
    """When the gust's peak reaches ``point`` [s]: when ``peak`` is ``point``'s projection."""
    return gust.start + (float(np.dot(point, gust.direction)) - gust.peak(gust.start, size)) / gust.speed
