"""The shipped FEPF1 and FEPF2 on a regression set of generated worlds: no seed of the
training set, the validation set or either protocol (docs/safety.md): every flight without
a contact and with every UAV home. A model that fails here is not shipped; nothing is ever
tuned to these worlds."""

from dataclasses import replace

import numpy as np
import pytest

from fepf_pymunk.controllers import make_controller
from fepf_pymunk.simulation.flight import fly
from fepf_pymunk.world.generator import GeneratorSettings, generate

REGRESSION_SEEDS = range(60001, 60013)  # 12 worlds, 4-14 UAVs; concave obstacles in every other one


def regression_world(seed: int):
    k = seed - REGRESSION_SEEDS.start
    return generate(4 + 2 * (k % 6), seed, 8, settings=GeneratorSettings(concave=k % 2 == 1), name=f"regression-{seed}")


@pytest.mark.parametrize("controller", ["fepf1", "fepf2"])
def test_shipped_models_fly_the_regression_set_clean(controller):
    bad = []
    for seed in REGRESSION_SEEDS:
        world = regression_world(seed)
        flight = fly(world, make_controller(controller, world))
        if flight.contacts or np.isnan(flight.arrival_time).any():
            bad.append((seed, len(flight.contacts), int(np.isnan(flight.arrival_time).sum())))
    assert bad == [], f"(seed, contacts, UAVs not home): {bad}"


def test_shipped_models_are_the_safe_design():
    from fepf_pymunk.fuzzy.genome import DESIGNS, is_monotone
    from fepf_pymunk.fuzzy.params import SHIPPED, load_params
    for name in ("fepf1-nocrowd", "fepf2"):
        params = load_params(SHIPPED[name])
        assert params.design == DESIGNS["safe"] and is_monotone(params.genome)
        assert params.provenance["design"] == "safe" and params.provenance["time_weight"] == 1.0
    crowd = load_params(SHIPPED["fepf1"])   # the default: FEPF1's genome with the crowd rules (docs/crowds.md)
    assert crowd.design == replace(DESIGNS["safe"], cooperation="crowd") and is_monotone(crowd.genome)
    for name in ("fepf1-paper", "fepf2-paper"):
        assert load_params(SHIPPED[name]).design == DESIGNS["paper"]


def test_the_clutter_models_are_the_safe_design_trained_with_clutter():
    """fepf1-clutter / fepf2-clutter (docs/clutter.md): the safe design with the Close row's
    floor, trained with every layout of worlds/clutter-training/ and validated on
    worlds/clutter-validation/, never on the suite or the maps they are judged on."""
    from fepf_pymunk.fuzzy.genome import is_monotone
    from fepf_pymunk.fuzzy.params import SHIPPED, load_params
    for name, tau in (("fepf1-clutter", "tau1"), ("fepf2-clutter", "tau2")):
        params = load_params(SHIPPED[name])
        p = params.provenance
        assert p["design"] == "safe" and p["close_floor"] == 2 and is_monotone(params.genome)
        assert params.threshold == tau
        layouts = {w.split("/")[-1].split("-")[0] for w in p["worlds"] if "clutter-training" in w}
        assert layouts == {"rooms", "maze", "city", "warehouse", "forest", "cells"}
        assert any("clutter-validation" in w for w in p["validation_worlds"])
        judged = [w for w in p["worlds"] + p["validation_worlds"] if "worlds/clutter/" in w or "worlds/maps" in w]
        assert not judged
