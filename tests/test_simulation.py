"""The loop: deterministic, bit for bit; metrics agree with the trajectories."""

import json
import sys

import numpy as np

from conftest import WORLDS, run_cli

sys.path.insert(0, str(WORLDS.parent / "bench"))
from common import random_world  # noqa: E402  (bench/common.py: the benchmarks' random worlds)
from fepf_pymunk.controllers import make_controller
from fepf_pymunk.metrics import summarize
from fepf_pymunk.simulation import fly
from fepf_pymunk.world import load_world


def test_same_world_twice_is_bit_identical():
    world = load_world(WORLDS / "head-on.toml")
    a = fly(world, make_controller("direct", world))
    b = fly(load_world(WORLDS / "head-on.toml"), make_controller("direct", world))
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.contacts == b.contacts
    assert summarize(a)["total_path_length_m"] == summarize(b)["total_path_length_m"]


def test_path_length_is_sum_of_step_displacements():
    world = load_world(WORLDS / "head-on.toml")
    flight = fly(world, make_controller("direct", world))
    for i in range(len(world.uavs)):
        flying = flight.active[:-1, i]
        steps = np.linalg.norm(np.diff(flight.positions[:, i], axis=0), axis=1)
        assert np.isclose(steps[flying].sum(), flight.path_length[i])


def test_run_json_matches_documented_shape(tmp_path):
    out = tmp_path / "run.json"
    proc = run_cli("run", WORLDS / "head-on.toml", "--controller", "direct", "--json", out)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    for key in ("world", "controller", "sim_time_s", "steps", "all_reached", "total_path_length_m",
                "min_separation_m", "collisions", "out_of_region", "uavs"):
        assert key in data
    assert data["world"] == "head-on" and data["controller"] == "direct"
    assert data["collisions"] >= 1 and data["all_reached"]
    assert {"name", "reached", "time_to_goal_s", "path_length_m", "min_separation_m",
            "collisions"} <= set(data["uavs"][0])
    assert sum(u["path_length_m"] for u in data["uavs"]) == np.round(data["total_path_length_m"], 3) or \
        abs(sum(u["path_length_m"] for u in data["uavs"]) - data["total_path_length_m"]) < 0.01
    assert "world 'head-on'" in proc.stdout
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary left behind


def test_unknown_controller_is_bad_input():
    proc = run_cli("run", WORLDS / "head-on.toml", "--controller", "warp")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith(f"{WORLDS / 'head-on.toml'}: --controller: unknown controller 'warp'")


def test_separations_match_dense_computation():
    from fepf_pymunk.simulation import separations
    rng = np.random.default_rng(11)
    for n, k in ((80, 30), (5, 8), (12, 12)):  # the k-d tree path and the small dense path
        _check_separations(random_world(n, k, seed=5), rng, separations)


def _check_separations(world, rng, separations):
    n = len(world.uavs)
    r = np.array([u.radius for u in world.uavs])
    for _ in range(5):
        p = rng.uniform(0, 300, (n, 2))
        active = rng.uniform(size=n) < 0.8
        got = separations(p, r, active, world)
        q, rr = p[active], r[active]
        gap = np.linalg.norm(q[:, None] - q[None], axis=2) - rr[:, None] - rr[None]
        np.fill_diagonal(gap, np.inf)
        dense = np.maximum(np.minimum(gap.min(axis=1), world.obstacle_set.clearance(q, rr).min(axis=1)), 0)
        assert np.allclose(got[active], dense)
        assert np.isinf(got[~active]).all()


def _step_by_step_metrics(flight, world, threshold):
    """The metrics as the loop once measured them: one ``separations`` call per step."""
    from fepf_pymunk.simulation import separations
    r = np.array([u.radius for u in world.uavs])
    flying = np.vstack([flight.active[:1], flight.active[:-1]])  # who flew into each sample
    min_sep = separations(flight.positions[0], r, flying[0], world)
    log = [min_sep.min()]
    below = min_sep < threshold
    entries = below.astype(int)
    for t in range(1, len(flight.times)):
        sep = separations(flight.positions[t], r, flying[t], world)
        log.append(sep.min())
        min_sep = np.minimum(min_sep, sep)
        now_below = sep < threshold
        entries += flying[t] & now_below & ~below
        below = np.where(flying[t], now_below, below)
    return np.where(np.isinf(min_sep), np.nan, min_sep), np.array(log), entries


def test_after_flight_metrics_equal_step_by_step_bit_for_bit():
    cases = [(load_world(WORLDS.parent / "tests" / "worlds" / "crossing4.toml"), "direct", 2.0),
             (load_world(WORLDS / "shapes.toml"), "fepf-handset", 2.0),
             (random_world(24, 10, seed=3), "direct", 4.0),  # past the dense sizes: the k-d tree paths
             (random_world(6, 4, seed=2), "direct", 120.0)]  # most start inside the threshold
    for world, controller, tau in cases:
        flight = fly(world, make_controller(controller, world), threshold=tau)
        min_sep, log, entries = _step_by_step_metrics(flight, world, tau)
        assert flight.min_separation.tobytes() == min_sep.tobytes()
        assert flight.separation_log.tobytes() == log.tobytes()
        assert flight.threshold_violations.tolist() == entries.tolist()
        assert entries.sum() > 0 or controller != "direct"  # the direct flights do enter tau
