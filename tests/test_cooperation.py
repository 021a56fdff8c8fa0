"""The crowd rules (controllers/cooperation.py): what each rule does to a pair, the FEPF's
compiled step equal to its numpy reference with them on, the paper's reading untouched."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fepf_pymunk.controllers.cooperation import (
    CO_PERSONAL,
    CO_SAFE_MISS,
    CO_STRENGTH,
    NONE,
    Cooperation,
    cooperative_push_at,
)
from fepf_pymunk.world.crowds import Crowd, generate_crowd

C = Cooperation(passing="right", following=True).packed   # the rules the pair tests below describe


def push(p, vi, vj, r=0.5, c=C):
    gap = math.hypot(*p) - 2 * r
    return np.array(cooperative_push_at(p[0], p[1], vi[0], vi[1], vj[0], vj[1], 2 * r, gap, c))


def test_head_on_both_swerve_right():
    """Two UAVs nose to nose: each is pushed to its own right (so they pass left side to
    left side), and the two pushes are opposite."""
    a = push((10.0, 0.0), (7.0, 0.0), (-7.0, 0.0))
    b = push((-10.0, 0.0), (-7.0, 0.0), (7.0, 0.0))
    assert a[1] < 0 and abs(a[0]) < 1e-12          # A flies +x: its right is -y
    assert b[1] > 0 and abs(b[0]) < 1e-12          # B flies -x: its right is +y
    assert np.allclose(a, -b)


def test_a_crossing_gives_way_to_the_right():
    """A flies east, B north from A's right, on a collision course: A slows and turns behind
    B (its push has a backward part), B turns right and goes ahead (a forward part)."""
    a = push((5.0, -5.0), (7.0, 0.0), (0.0, 7.0))
    b = push((-5.0, 5.0), (0.0, 7.0), (7.0, 0.0))
    assert a[0] < 0 and a[1] < 0      # back and to A's right
    assert b[1] > 0 and b[0] > 0      # ahead and to B's right
    assert np.allclose(a, -b)


def test_a_pair_that_already_misses_widely_on_the_other_side_widens_it():
    """Head-on but offset so that B passes on A's right, clear of the convention's side:
    A is pushed left (away from B's line), not across it."""
    a = push((20.0, -2.2), (7.0, 0.0), (-7.0, 0.0))   # a surface miss of 1.2 m, B 2.2 m to the right
    assert a[1] > 0


def test_following_brakes_and_parallel_or_separating_pairs_push_nothing():
    follow = push((4.0, 0.0), (7.0, 0.0), (2.0, 0.0))       # a slower UAV ahead, the same way
    assert follow[0] < 0 and abs(follow[1]) < 1e-12
    assert np.allclose(push((0.0, 2.5), (7.0, 0.0), (7.0, 0.0)), 0.0)    # side by side, same velocity
    assert np.allclose(push((5.0, 0.0), (-7.0, 0.0), (7.0, 0.0)), 0.0)   # flying apart
    assert np.allclose(push((30.0, 0.0), (1.0, 0.0), (-1.0, 0.0)), 0.0)  # closing, but beyond the horizon's miss


def test_without_following_a_queue_swerves_instead_of_braking():
    off = Cooperation(passing="right", following=False).packed
    swerve = push((4.0, 0.0), (7.0, 0.0), (2.0, 0.0), c=off)
    assert abs(swerve[0]) < 1e-12 and swerve[1] < 0     # keeps right past the slower UAV


def test_the_push_fades_with_the_predicted_miss_and_the_time_to_it():
    near = np.linalg.norm(push((6.0, 0.0), (7.0, 0.0), (-7.0, 0.0)))
    far = np.linalg.norm(push((30.0, 0.0), (7.0, 0.0), (-7.0, 0.0)))
    assert near > far > 0
    assert near <= C[CO_STRENGTH] + 1e-12
    miss = C[CO_SAFE_MISS]
    safe = np.linalg.norm(push((20.0, -(1.0 + miss + 1e-6)), (7.0, 0.0), (-7.0, 0.0)))   # a surface miss just safe
    assert safe == 0.0
    assert np.linalg.norm(push((20.0, -(1.0 + 0.9 * miss)), (7.0, 0.0), (-7.0, 0.0))) > 0.0   # just short of it


def test_personal_space_pushes_straight_away_whatever_the_motion():
    close = push((1.2, 0.0), (0.0, 0.0), (0.0, 0.0))      # a gap of 0.2 m, both still
    assert close[0] < 0 and abs(close[1]) < 1e-12
    assert np.allclose(push((1.0 + C[CO_PERSONAL] + 1e-9, 0.0), (0.0, 0.0), (0.0, 0.0)), 0.0)


def test_the_conventions_mirror_and_bad_values_are_refused():
    left = Cooperation(passing="left", following=True).packed
    a = push((10.0, 0.0), (7.0, 0.0), (-7.0, 0.0), c=left)
    assert a[1] > 0
    for bad in (dict(mode="swarm"), dict(passing="up"), dict(horizon=0.0), dict(strength=-1.0),
                dict(follow_cos=2.0), dict(following=1)):
        with pytest.raises(ValueError):
            Cooperation(**bad)


def _crowd_fepf(world, cooperation: str):
    from dataclasses import replace

    from fepf_pymunk.controllers.fepf import Fepf
    from fepf_pymunk.fuzzy.params import SHIPPED, load_params
    params = load_params(SHIPPED["fepf1"])
    return Fepf.build(world, replace(params, design=replace(params.design, cooperation=cooperation)),
                      name="fepf1-" + cooperation)


@pytest.mark.parametrize("kind, n", [("antipodal", 24), ("doorway", 30), ("dense", 40)])
def test_the_compiled_fepf_step_is_its_reference_with_the_crowd_rules_on(libm_reference, kind, n):
    """Bit for bit on states of a crowd flight (the reference with libm's arctan2, as the
    kernel's other tests)."""
    from fepf_pymunk import fly
    world, _ = generate_crowd(Crowd(kind, n), 3)
    controller = _crowd_fepf(world, "crowd")
    flight = fly(world, controller, max_time=8.0)
    for k in range(0, len(flight.times), 23):
        obs = flight.observation(k)
        a = obs.active   # a parked UAV's row is no force of the reference's (as tests/test_kernel.py)
        assert np.array_equal(controller(obs)[a], controller.reference(obs)[a]), k


def test_the_crowd_rules_bring_a_crowd_home_that_the_papers_reading_does_not():
    """The same FEPF1 genome on a 20-UAV group swap: the paper's reading leaves UAVs
    circling when time is up (15 of 20 home); with the crowd rules every UAV is home."""
    from fepf_pymunk import fly
    world, _ = generate_crowd(Crowd("swap", 20), 1)
    paper = fly(world, _crowd_fepf(world, "none"))
    crowd = fly(world, _crowd_fepf(world, "crowd"))
    assert np.isfinite(crowd.arrival_time).all()
    assert not np.isfinite(paper.arrival_time).all()


def test_epf_flies_the_crowd_rules_and_epf_paper_the_papers_reading():
    from fepf_pymunk import make_controller
    world, _ = generate_crowd(Crowd("swap", 8), 1)
    assert make_controller("epf", world).cooperation.on
    assert make_controller("epf-paper", world).cooperation == NONE
    assert make_controller("apf-paper", world).cooperation == NONE


def test_the_natural_convention_widens_the_side_each_pair_is_on_and_is_the_default():
    """Head-on, B slightly to A's left: under "natural" A goes right and B (seeing A to its
    left too) goes right as well: opposite pushes, the miss widened; under "right" the same
    pair crosses over to keep right. Dead centre, "natural" swerves right. The defaults are
    the choice of tuning.crowd_rules."""
    nat = Cooperation(passing="natural").packed
    a = push((10.0, 0.4), (7.0, 0.0), (-7.0, 0.0), c=nat)
    b = push((-10.0, -0.4), (-7.0, 0.0), (7.0, 0.0), c=nat)
    assert a[1] < 0 and b[1] > 0 and np.allclose(a, -b)
    assert push((10.0, -0.4), (7.0, 0.0), (-7.0, 0.0), c=nat)[1] > 0    # B on A's right: A goes left
    assert push((10.0, -0.4), (7.0, 0.0), (-7.0, 0.0), c=C)[1] < 0      # keep right: across anyway
    assert push((10.0, 0.0), (7.0, 0.0), (-7.0, 0.0), c=nat)[1] < 0     # dead centre: right
    assert Cooperation().passing == "natural" and Cooperation().following is False


VELOCITY = st.tuples(st.floats(-9.0, 9.0), st.floats(-9.0, 9.0))


@given(angle=st.floats(0.0, 2 * math.pi), beyond=st.floats(0.0, 20.0), vi=VELOCITY, vj=VELOCITY,
       r=st.floats(0.1, 2.0), personal=st.floats(0.1, 5.0))
def test_a_pair_beyond_its_pair_reach_pushes_exactly_nothing(angle, beyond, vi, vj, r, personal):
    """What lets the compiled step's neighbour search keep only the pairs within
    ``pair_reach`` of their present speeds: beyond it the push is exactly zero, however the
    two move."""
    rules = Cooperation(personal=personal)
    speed_sum = math.hypot(*vi) + math.hypot(*vj)
    gap = rules.pair_reach(speed_sum) + beyond
    centre = gap + 2 * r
    p = (centre * math.cos(angle), centre * math.sin(angle))
    assert tuple(push(p, vi, vj, r=r, c=rules.packed)) == (0.0, 0.0)


def test_the_pair_reach_is_tight_head_on():
    """Head on at full speed, a pair just inside the reach (1 mm) does push."""
    rules = Cooperation()
    v = 7.0
    gap = 2 * v * rules.horizon + rules.safe_miss - 1e-3   # they close 28 m in the horizon, then miss by 2 m less 1 mm
    assert rules.pair_reach(2 * v) > gap
    a = push((gap + 1.0, 0.0), (v, 0.0), (-v, 0.0), c=rules.packed)
    assert np.hypot(*a) > 0.0


def test_a_closing_pair_whose_relative_speed_underflows_is_no_division_by_zero():
    """Found by the property above: closing (p . w > 0) at a relative speed whose square is
    0 in floating point raised ZeroDivisionError inside the compiled step; it pushes nothing."""
    assert tuple(push((0.0, -5.0), (0.0, -2.6e-185), (0.0, 0.0))) == (0.0, 0.0)
