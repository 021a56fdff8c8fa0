"""navground's behaviours as controllers (controllers/navground.py, issue 32): every
behaviour navground registers flies here by name, with its properties; what a UAV sees is
what its agent sees; bad names and properties are one line, exit 2."""

from __future__ import annotations

import numpy as np
import pytest

from fepf_pymunk import fly, load_world, make_controller, summarize
from fepf_pymunk.controllers.navground import NavgroundError, behaviours, check
from fepf_pymunk.world.crowds import Crowd, generate_crowd

from conftest import ROOT, run_cli

AVOIDING = ("HL", "HRVO", "ORCA")   # (SocialForce pushes, and touches here; Dummy and PyDummy fly straight)


def test_every_registered_behaviour_is_a_controller():
    names = behaviours()
    assert set(AVOIDING) | {"Dummy"} <= set(names)
    world = load_world(ROOT / "worlds" / "head-on.toml")
    for b in names:
        s = summarize(fly(world, make_controller(f"navground:{b}", world)))
        assert s["all_arrived"], b


@pytest.mark.parametrize("behaviour", AVOIDING)
def test_an_avoiding_behaviour_avoids_where_dummy_does_not(behaviour):
    """Four UAVs crossing at the centre: the avoiding behaviours keep their safety margin
    (half of tau1 a side: a 1 m gap) without a contact; navground's Dummy flies straight
    through them."""
    world, _ = generate_crowd(Crowd("antipodal", 4), 3)
    s = {b: summarize(fly(world, make_controller(f"navground:{b}", world))) for b in (behaviour, "Dummy")}
    assert s[behaviour]["contacts"] == 0 and s[behaviour]["min_separation_m"] > 0.9 and s[behaviour]["all_arrived"]
    assert s["Dummy"]["contacts"] > 0


def test_properties_from_the_name_reach_the_behaviour():
    world = load_world(ROOT / "worlds" / "head-on.toml")
    c = make_controller("navground:HL?tau=0.3,resolution=51", world)
    assert c.properties == {"tau": 0.3, "resolution": 51}
    fly(world, c, max_time=0.5)
    b = c._agents[0].behavior
    assert b.get("tau") == pytest.approx(0.3) and b.get("resolution") == 51


def test_the_agents_see_as_far_as_the_uavs():
    """The state estimation's range is the observation's sensing range (and the behaviours'
    horizon at most it)."""
    world = load_world(ROOT / "worlds" / "head-on.toml")
    c = make_controller("navground:ORCA", world)
    from fepf_pymunk.simulation.flight import Simulation
    sim = Simulation(world=world, controller=c)
    obs = sim.observe()
    c(obs._replace(sensing_range=12.5))
    assert all(a.state_estimation.range == pytest.approx(12.5) for a in c._agents)
    assert all(a.behavior.horizon == pytest.approx(12.5) for a in c._agents)


@pytest.mark.parametrize("name, field", [("navground:Nope", "navground:Nope"), ("navground:ORCA?nope=1", "nope"),
                                          ("navground:ORCA?time_horizon=abc", "time_horizon"),
                                          ("navground:HL?tau", "tau")])
def test_bad_names_and_properties_are_one_line_exit_2(name, field):
    with pytest.raises(NavgroundError) as e:
        check(name)
    assert field in str(e.value)
    r = run_cli("run", ROOT / "worlds" / "head-on.toml", "--controller", name, "--quiet")
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert field in r.stderr


def test_a_parked_uav_is_out_of_every_agents_sight():
    """A UAV parked at its goal is no longer in the airspace: its agent waits far away, and
    the other's command is what it would be alone."""
    from fepf_pymunk.simulation.flight import Simulation
    world = load_world(ROOT / "worlds" / "head-on.toml")
    c = make_controller("navground:ORCA", world)
    obs = Simulation(world=world, controller=c).observe()
    alone = make_controller("navground:ORCA", world)
    both = c(obs._replace(active=np.array([True, False])))
    assert min(abs(v) for v in c._agents[1].position) > 1e6
    far = obs._replace(positions=np.array([obs.positions[0], [1e7, 1e7]]), active=np.array([True, False]))
    assert np.array_equal(both[0], alone(far)[0])
