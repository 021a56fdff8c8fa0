"""Controller registry: a name on the command line -> a factory building the controller."""

from __future__ import annotations

from typing import Callable

import numpy as np

from fepf_pymunk.controllers.base import Controller, Observation, steer_force
from fepf_pymunk.controllers.direct import Direct
from fepf_pymunk.world import WorldSpec

Factory = Callable[..., Controller]

def _fepf(world: WorldSpec, params: str | None = None, rng=None, name: str = "fepf",
          default: str | None = None) -> Controller:
    from fepf_pymunk.controllers.fepf import Fepf
    from fepf_pymunk.params import load_params
    return Fepf.build(world, load_params(params or default), name=name)


def _potential(rotated: bool):
    def factory(world: WorldSpec, params: str | None = None, rng=None) -> Controller:
        from fepf_pymunk.controllers.potential import PotentialField
        if params is not None:
            raise ValueError("--params is for the fuzzy controllers; APF and EPF take their documented defaults")
        return PotentialField(name="epf" if rotated else "apf", rotated=rotated)
    return factory


CONTROLLERS: dict[str, Factory] = {
    "direct": lambda world, params=None, rng=None: Direct(),
    "apf": _potential(rotated=False),
    "epf": _potential(rotated=True),
    "fepf": _fepf,
}


def make_controller(name: str, world: WorldSpec, params: str | None = None,
                    rng: np.random.Generator | None = None) -> Controller:
    """Build a controller by name; ``rng`` is the only source of randomness it may use."""
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller '{name}' (choose from {', '.join(CONTROLLERS)})") from None
    return factory(world, params=params, rng=rng)


__all__ = ["CONTROLLERS", "Controller", "Observation", "make_controller", "steer_force"]
