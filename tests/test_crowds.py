"""The generated crowds (world/crowds.py) and their sets (tuning/crowd_sets.py): every kind
seeded and byte for byte, the scenes as the literature draws them, passages declared,
bad requests refused in one line, the committed sets what their seeds write, and the
crowd models (tuning/crowd_models.py) what their command writes."""

from __future__ import annotations

import numpy as np
import pytest

from fepf_pymunk.world.crowds import CROWDS, PASSAGE_KINDS, PASSAGE_M, Crowd, generate_crowd, max_time

from conftest import ROOT, run_cli

SIZES = {"crossing": 16, "blocks": 16}   # the rest: 10 (two groups: even)


@pytest.mark.parametrize("kind", CROWDS)
def test_every_kind_is_seeded_byte_for_byte_and_two_seeds_are_two_worlds(kind):
    n = SIZES.get(kind, 10)
    world, text = generate_crowd(Crowd(kind, n), 4)
    again, text_again = generate_crowd(Crowd(kind, n), 4)
    _, other = generate_crowd(Crowd(kind, n), 5)
    assert text == text_again and text != other
    assert len(world.uavs) == n and world.route == "auto"
    starts = np.array([u.start for u in world.uavs])
    gaps = np.hypot(*(starts[:, None] - starts[None]).transpose(2, 0, 1))[np.triu_indices(n, 1)]
    assert gaps.min() > 2 * world.uavs[0].radius   # nobody starts touching
    w, h = world.size
    goals = np.array([u.goal for u in world.uavs])
    assert (goals > 0).all() and (goals[:, 0] < w).all() and (goals[:, 1] < h).all()
    assert bool(world.passages) == (kind in PASSAGE_KINDS)


def test_the_antipodal_circle_sends_each_uav_to_the_opposite_point():
    world, _ = generate_crowd(Crowd("antipodal", 24), 1)
    s, g = np.array([u.start for u in world.uavs]), np.array([u.goal for u in world.uavs])
    centre = g.mean(axis=0)
    # each goal is its start mirrored through the centre (the start's seeded jitter aside)
    assert np.abs((s - centre) + (g - centre)).max() < 0.2
    radius = np.hypot(*(g - centre).T)
    assert np.ptp(radius) < 2e-3 and radius.min() >= 20.0 - 1e-3   # (coordinates written to the millimetre)


def test_a_passage_spans_the_door_and_a_bottleneck_is_one_way():
    world, _ = generate_crowd(Crowd("bottleneck", 12), 2)
    (door,) = world.passages
    assert door.width == pytest.approx(PASSAGE_M["bottleneck"])
    a, b = np.array(door.a), np.array(door.b)
    t = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-t[1], t[0]])
    side = lambda p: np.sign((np.array(p) - a) @ normal)   # noqa: E731
    assert {side(u.start) for u in world.uavs} == {side(world.uavs[0].start)}   # all start on one side ...
    assert {side(u.goal) for u in world.uavs} == {-side(world.uavs[0].start)}   # ... bound for the other
    wide, _ = generate_crowd(Crowd("doorway", 12, passage=9.0), 2)
    assert wide.passages[0].width == pytest.approx(9.0)


def test_max_time_allows_the_passage_at_one_lane_a_tau():
    """A 4 m door holds one lane of 2 m pitch: 120 UAVs need at least 120 x 2 / 7 s; twice
    that is allowed on top of three times the bound and a minute."""
    assert max_time(Crowd("bottleneck", 120), 10.0) == pytest.approx(3 * 10 + 60 + 2 * 120 * 2.0 / 7.0)
    assert max_time(Crowd("antipodal", 120), 10.0) == pytest.approx(90.0)


@pytest.mark.parametrize("args, flag", [
    (["--layout", "swap", "--uavs", "9"], "--uavs"),
    (["--layout", "crossing", "--uavs", "10"], "--uavs"),
    (["--layout", "antipodal", "--uavs", "2"], "--uavs"),
    (["--layout", "antipodal", "--uavs", "8", "--passage", "5"], "--passage"),
    (["--layout", "doorway", "--uavs", "8", "--passage", "0.8"], "--passage"),
    (["--layout", "dense", "--uavs", "8", "--spacing", "1"], "--spacing"),
])
def test_a_bad_crowd_request_is_one_line_naming_the_flag(tmp_path, args, flag):
    out = tmp_path / "w.toml"
    r = run_cli("generate", *args, "--seed", "1", "--out", out)
    assert r.returncode == 2 and flag in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_generate_writes_the_crowd_the_library_draws(tmp_path):
    out = tmp_path / "c.toml"
    r = run_cli("generate", "--layout", "corridor", "--uavs", "12", "--seed", "3", "--out", out)
    assert r.returncode == 0, r.stderr
    assert out.read_text() == generate_crowd(Crowd("corridor", 12), 3)[1]


def test_the_committed_crowd_sets_are_what_their_seeds_write():
    """worlds/crowd, crowd-training, crowd-validation and crowd-holdout, byte for byte, from disjoint seeds."""
    from tuning.crowd_sets import SETS, world_texts
    seen: set[str] = set()
    for name, spec in SETS.items():
        texts = world_texts(name)
        folder = ROOT / spec.folder
        assert sorted(p.name for p in folder.glob("*.toml")) == sorted(texts)
        for file_name, text in texts.items():
            assert (folder / file_name).read_text() == text, f"{spec.folder}/{file_name}"
        uavs = {tuple(line for line in t.splitlines() if line.startswith("start")) for t in texts.values()}
        assert not uavs & seen   # no world in two sets
        seen |= uavs
    assert len(world_texts("suite")) >= 36


def test_the_crowd_models_are_the_shipped_genomes_with_the_rules_on():
    from fepf_pymunk.fuzzy.params import SHIPPED, load_params
    from tuning.crowd_models import SOURCES, crowd_model
    for name, source in SOURCES.items():
        assert SHIPPED[f"{name}-crowd"].read_text() == crowd_model(source)
        crowd, shipped = load_params(SHIPPED[f"{name}-crowd"]), load_params(source)
        assert np.array_equal(crowd.genome, shipped.genome) and crowd.threshold == shipped.threshold
        assert crowd.design.cooperation == "crowd" and shipped.design.cooperation == "none"
    # FEPF1 with the rules is the default (docs/crowds.md); FEPF2 stays the paper's reading, the rules beside
    assert SHIPPED["fepf1"] == SHIPPED["fepf1-crowd"] and SHIPPED["fepf1-nocrowd"] == SOURCES["fepf1"]
    assert SHIPPED["fepf2"] == SOURCES["fepf2"]


def test_the_gas_crowd_retrainings_are_records_that_fly_as_plugins():
    """tuning/results/crowd/fepf{1,2}-ga.toml (docs/crowds.md, "The FEPF trained with crowds"):
    crowd-design parameter files, flown as ``tuning.crowd_models:ga_fepf1`` / ``ga_fepf2``;
    FEPF2's is the shipped genome as the Close row's floor repairs it (nothing beat it)."""
    from fepf_pymunk import make_controller
    from fepf_pymunk.fuzzy.genome import close_floor
    from fepf_pymunk.fuzzy.params import SHIPPED, load_params
    from tuning.crowd_models import OUT
    world, _ = generate_crowd(Crowd("antipodal", 8), 1)
    for name, tau in (("fepf1", 2.0), ("fepf2", 4.0)):
        record = load_params(OUT / f"{name}-ga.toml")
        assert record.design.cooperation == "crowd" and record.design.close_floor == 2
        controller = make_controller(f"tuning.crowd_models:ga_{name}", world)
        assert abs(controller.threshold - tau) < 1e-9 and controller.cooperation.safe_miss == 2.0 + round(tau - 2.0)
    shipped = load_params(SHIPPED["fepf2"]).genome
    assert np.array_equal(load_params(OUT / "fepf2-ga.toml").genome, close_floor(shipped, 2))
