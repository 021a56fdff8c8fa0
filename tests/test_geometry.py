"""Geometry: triangulation keeps the area, hulls are Qhull's, batched distances match brute force."""

import numpy as np
import pytest

from fepf_pymunk.geometry import (PolygonBatch, convex_hull, self_intersection, signed_area,
                                  triangulate)

U_SHAPE = np.array([[0, 0], [30, 0], [30, 30], [22, 30], [22, 8], [8, 8], [8, 30], [0, 30]], float)


@pytest.mark.parametrize("poly", [U_SHAPE, U_SHAPE[::-1], np.array([[0, 0], [4, 0], [4, 3]], float),
                                  np.array([[0, 0], [10, 0], [10, 10], [5, 2], [0, 10]], float)])
def test_triangulation_covers_the_polygon(poly):
    tris = triangulate(poly)
    assert len(tris) == len(poly) - 2
    assert all(signed_area(t) > 0 for t in tris)
    assert np.isclose(sum(signed_area(t) for t in tris), abs(signed_area(poly)))


def test_hull_of_u_is_its_box():
    hull = convex_hull(U_SHAPE)
    assert signed_area(hull) == pytest.approx(900.0)
    assert len(hull) == 4


def test_self_intersection():
    assert self_intersection(U_SHAPE) is None
    assert self_intersection(np.array([[0, 0], [10, 10], [10, 0], [0, 10]], float)) == (0, 2)


def test_batched_distance_matches_brute_force():
    rng = np.random.default_rng(3)
    polys = [U_SHAPE + 50, convex_hull(rng.uniform(0, 20, (12, 2))), np.array([[0, 0], [4, 0], [4, 3]], float)]
    batch = PolygonBatch.of(polys)
    points = rng.uniform(-10, 90, (200, 2))
    n, kk = len(points), len(polys)
    dist, near = batch.surface(np.repeat(points, kk, axis=0), np.tile(np.arange(kk), n))
    dist, near = dist.reshape(n, kk), near.reshape(n, kk, 2)
    for k, poly in enumerate(polys):
        a, b = poly, np.roll(poly, -1, axis=0)
        for n, p in enumerate(points):
            ab = b - a
            t = np.clip(((p - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
            d = np.linalg.norm(a + t[:, None] * ab - p, axis=1).min()
            # crossing-number inside test, written independently
            inside = False
            for (x1, y1), (x2, y2) in zip(a, b):
                if (y1 > p[1]) != (y2 > p[1]) and p[0] < x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1):
                    inside = not inside
            assert dist[n, k] == pytest.approx(-d if inside else d)
            assert np.linalg.norm(near[n, k] - p) == pytest.approx(d)
