"""Ellipse fitting against ellipses of known axes and angle, noise included; nearest points."""

import math

import numpy as np
import pytest

from fepf_pymunk.controllers.ellipse import Ellipse, fit_ellipse


@pytest.mark.parametrize("center,a,b,angle", [((0, 0), 5, 2, 0.0), ((120, -40), 30, 8, 1.1),
                                              ((3, 4), 10, 9.5, 2.9), ((50, 50), 20, 3, math.pi / 2)])
def test_fit_recovers_known_ellipse(center, a, b, angle):
    truth = Ellipse(center, a, b, angle)
    fit = fit_ellipse(truth.boundary(40))
    assert np.allclose(fit.center, center, atol=1e-6)
    assert fit.semi_major == pytest.approx(a, rel=1e-6) and fit.semi_minor == pytest.approx(b, rel=1e-6)
    if a / b > 1.01:
        assert math.isclose(math.cos(2 * (fit.angle - angle)), 1.0, abs_tol=1e-9)


def test_fit_with_noise_and_partial_arc():
    rng = np.random.default_rng(5)
    truth = Ellipse((10, 20), 25, 10, 0.6)
    t = rng.uniform(0.3, 2 * math.pi - 0.3, 200)  # an arc with a gap, like enclosing points
    pts = truth.world(np.stack([25 * np.cos(t), 10 * np.sin(t)], axis=1)) + rng.normal(0, 0.2, (200, 2))
    fit = fit_ellipse(pts)
    assert np.allclose(fit.center, (10, 20), atol=0.3)
    assert fit.semi_major == pytest.approx(25, rel=0.02) and fit.semi_minor == pytest.approx(10, rel=0.03)
    assert abs(math.remainder(fit.angle - 0.6, math.pi)) < 0.02


def test_degenerate_points_fall_back_to_covariance():
    line = np.stack([np.linspace(0, 10, 20), np.zeros(20)], axis=1)
    fit = fit_ellipse(line)
    assert fit.semi_major > fit.semi_minor >= 0 and np.isfinite(fit.semi_major)


def test_enclosing_contains_every_point():
    rng = np.random.default_rng(1)
    pts = rng.normal(0, 5, (100, 2))
    e = fit_ellipse(pts).enclosing(pts, 0.05)
    assert (e.radial(pts) <= 1 / 1.05 + 1e-12).all()


def test_nearest_point_matches_dense_sampling():
    e = Ellipse((3, -2), 12, 4, 0.4)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-20, 25, (300, 2))
    dist, near = e.nearest(pts)
    dense = e.boundary(100_000)
    brute = np.linalg.norm(pts[:, None] - dense[None], axis=2).min(axis=1)
    assert np.allclose(np.abs(dist), brute, atol=1e-5)
    assert np.allclose(e.radial(near), 1.0, atol=1e-9)
    assert ((dist < 0) == (e.radial(pts) < 1)).all()


def test_nearest_at_on_a_circle_by_hand():
    """With equal semi-axes the ellipse is a circle: distance |p - c| - r along the ray."""
    from fepf_pymunk.controllers.ellipse import nearest_at
    d, x, y = nearest_at(4.0 + 3.0, -1.0 + 4.0, 4.0, -1.0, 2.0, 2.0, math.cos(0.7), math.sin(0.7))
    assert (d, x, y) == pytest.approx((3.0, 4.0 + 1.2, -1.0 + 1.6), abs=1e-12)
    d, x, y = nearest_at(4.5, -1.0, 4.0, -1.0, 2.0, 2.0, 1.0, 0.0)
    assert (d, x, y) == pytest.approx((-1.5, 6.0, -1.0), abs=1e-12)
    # on the major axis of an ellipse, outside: the vertex is nearest
    assert nearest_at(10.0, 0.0, 0.0, 0.0, 5.0, 2.0, 1.0, 0.0) == pytest.approx((5.0, 5.0, 0.0), abs=1e-12)
