"""The tracker (simulation/tracking.py): a steady-state Kalman filter of each UAV's seen state."""

from __future__ import annotations

import numpy as np
import pytest

from fepf_pymunk.simulation.step import Observation
from fepf_pymunk.simulation.tracking import Tracked, Tracker, TrackerParams, carried, steady_state
from fepf_pymunk.world.air import LEVELS, Sensing

DT = 0.05


def _observation(pos: np.ndarray, vel: np.ndarray) -> Observation:
    n = len(pos)
    return Observation(time=0.0, dt=DT, positions=pos, velocities=vel, radii=np.ones(n), speeds=np.full(n, 7.0),
                       masses=np.ones(n), goals=np.zeros((n, 2)), active=np.ones(n, dtype=bool),
                       obstacles=None, size=(300.0, 300.0))  # type: ignore[arg-type]


def _track(tracker: Tracker, truth_pos: np.ndarray, truth_vel: np.ndarray, sensing: Sensing,
           rng: np.random.Generator) -> np.ndarray:
    """Feed ``truth`` (T, N, 2) through the sensors' model (noise, delay) and the tracker:
    the tracked positions (T, N, 2)."""
    d = sensing.delay_steps
    out = np.empty_like(truth_pos)
    for t in range(len(truth_pos)):
        k = max(0, t - d)
        seen_p = truth_pos[k] + sensing.position_noise * rng.standard_normal(truth_pos[k].shape)
        seen_v = truth_vel[k] + sensing.velocity_noise * rng.standard_normal(truth_vel[k].shape)
        out[t] = tracker.observe(_observation(seen_p, seen_v)).positions
    return out


def test_the_gain_is_the_riccati_fixed_point():
    """One more step of the filter's covariance recursion leaves P where it is."""
    k, p = steady_state(DT, 2.0, 1.0, 3.0)
    f = np.array([[1.0, DT], [0.0, 1.0]])
    g = np.array([[0.5 * DT * DT], [DT]])
    predicted = f @ p @ f.T + g @ g.T * 9.0
    k1 = predicted @ np.linalg.inv(predicted + np.diag([4.0, 1.0]))
    assert np.allclose(k1, k) and np.allclose((np.eye(2) - k1) @ predicted, p)
    assert np.sqrt(p[0, 0]) < 2.0 / 4   # four times better than one reading


def test_exact_readings_are_taken_as_they_are():
    k, _ = steady_state(DT, 0.0, 0.0, 3.0)
    assert np.allclose(k, np.eye(2), atol=1e-6)


def test_a_steady_track_is_found_exactly_and_the_delay_carried_over():
    """Noiseless readings of a UAV at constant velocity, 4 steps late: the tracked position
    is where it is now."""
    sensing = Sensing(position_noise=0.0, velocity_noise=0.0, delay_steps=4)
    tracker = Tracker(sensing, DT, TrackerParams())
    t = np.arange(200)[:, None, None] * DT
    vel = np.broadcast_to(np.array([[3.0, -1.0]]), (200, 1, 2))
    pos = np.array([[10.0, 20.0]]) + t * vel
    tracked = _track(tracker, pos, vel, sensing, np.random.default_rng(0))
    assert np.abs(tracked[10:] - pos[10:]).max() < 1e-6


@pytest.mark.parametrize("level", ["severe", "extreme"])
def test_the_error_on_a_steady_track_is_the_one_predicted(level):
    """Many UAVs at constant velocity, seen with the level's noise and delay: the tracked
    positions' error (per coordinate, once settled) is the tracker's position_sigma within
    10 %, and a quarter or less of the raw noise."""
    sensing = LEVELS[level].sensing
    tracker = Tracker(sensing, DT, TrackerParams())
    rng = np.random.default_rng(7)
    n, steps = 400, 300
    vel = np.broadcast_to(rng.uniform(-7, 7, (1, n, 2)), (steps, n, 2))
    pos = rng.uniform(0, 300, (1, n, 2)) + np.arange(steps)[:, None, None] * DT * vel
    tracked = _track(tracker, pos, vel, sensing, rng)
    error = np.sqrt(((tracked[100:] - pos[100:]) ** 2).mean())
    assert error == pytest.approx(tracker.position_sigma, rel=0.10)
    assert error <= sensing.position_noise / 4


def test_the_delay_adds_to_the_predicted_error():
    _, p = steady_state(DT, 2.0, 1.0, 3.0)
    assert carried(p, DT, 4, 3.0)[0, 0] > p[0, 0] and np.array_equal(carried(p, DT, 0, 3.0), p)


def test_an_impossible_acceleration_sigma_is_refused():
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="accel_sigma"):
            TrackerParams(bad)


def test_a_tracked_flight_sees_its_uavs_closer_to_where_they_are():
    """The loop's tracker: at the extreme level a tracked EPF flight's seen positions are
    within a third of the untracked flight's error; in calm air +track flies bit for bit
    like the controller alone (nothing to track)."""
    from fepf_pymunk import fly, generate, make_controller
    world = generate(6, 3)
    errors = {}
    for name in ("epf", "epf+track"):
        flight = fly(world, make_controller(name, world), seed=3, disturbance=LEVELS["extreme"])
        flying = flight.active.astype(bool)
        flying[0] = False
        errors[name] = np.sqrt(((flight.seen_positions - flight.positions)[flying] ** 2).mean())
    assert errors["epf+track"] < errors["epf"] / 3
    calm = [fly(world, make_controller(name, world)) for name in ("epf", "epf+track")]
    assert np.array_equal(calm[0].positions, calm[1].positions)
    assert calm[1].controller == "epf+track"


def test_track_and_shield_compose_in_either_order():
    from fepf_pymunk import generate, make_controller
    world = generate(4, 1)
    for name in ("fepf1+track+shield", "fepf1+shield+track"):
        c = make_controller(name, world)
        assert c.tracker == TrackerParams() and c.shield is not None and c.threshold > 0
    assert isinstance(make_controller("epf+track", world), Tracked)


def test_the_command_line_names_it_and_refuses_a_wrong_one(tmp_path):
    from conftest import WORLDS, run_cli
    r = run_cli("compare", "--controllers", "epf+shield+track", "--uavs", "4", "--cases", "1", "--workers", "1",
                "--disturbance", "severe", "--out", tmp_path / "c", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "epf+track+shield" in (tmp_path / "c" / "robustness.csv").read_text()   # one spelling
    r = run_cli("run", WORLDS / "head-on.toml", "--controller", "epf+trak", "--quiet")
    assert r.returncode == 2 and "+track on tracked states" in r.stderr
