"""Layer 4, ``controllers``: the methods — APF and EPF (``potential``), FEPF (``fepf``,
its compiled step ``kernel``, ``fields``, ``blocking``, ``ellipse``, ``explain``), ORCA
(``orca``), navground's behaviours (``navground``: ``navground:NAME``, the navground extra),
``direct`` — each a pure function of the ``simulation.step`` observation,
the autopilot they share (``base``), the crowd rules every potential field flies
between UAVs (``cooperation``), and this registry: a name on the command line -> a
factory building the controller, plugins included (``plugins``: entry points and
``package.module:factory``).

May import: ``util``, ``world``, ``fuzzy``, ``simulation`` (its step contract, the
safety filter ``NAME+shield`` wraps). Never the evaluation, the renderer or the command line.
"""

from __future__ import annotations

import importlib.util
from typing import Callable

from fepf_pymunk.controllers import navground
from fepf_pymunk.controllers.base import steer_force
from fepf_pymunk.controllers.direct import Direct
from fepf_pymunk.simulation.step import Controller, Observation
from fepf_pymunk.world.spec import WorldSpec

Factory = Callable[..., Controller]

def _fepf(shipped: str | None = None):
    """FEPF with a parameter file: --params, else a shipped one (plain `fepf` is FEPF1)."""
    def factory(world: WorldSpec, params: str | None = None) -> Controller:
        from fepf_pymunk.controllers.fepf import Fepf
        from fepf_pymunk.fuzzy.params import DEFAULT_PARAMS, SHIPPED, load_params
        if params is not None and shipped is not None:
            raise ValueError(f"{shipped} is a shipped parameter file; use --controller fepf --params FILE")
        path = params if params is not None else SHIPPED[shipped] if shipped is not None else DEFAULT_PARAMS
        return Fepf.build(world, load_params(path), name=shipped or "fepf")
    return factory


def _potential(rotated: bool, paper: bool = False):
    """APF or EPF: with the crowd rules between UAVs (controllers/cooperation.py), or as the
    paper reads them (``-paper``: every UAV pushes as a static obstacle, bit for bit)."""
    def factory(world: WorldSpec, params: str | None = None) -> Controller:
        from fepf_pymunk.controllers.cooperation import NONE, Cooperation
        from fepf_pymunk.controllers.potential import PotentialField
        if params is not None:
            raise ValueError("--params is for the fuzzy controllers; APF and EPF take their documented defaults")
        name = ("epf" if rotated else "apf") + ("-paper" if paper else "")
        return PotentialField(name=name, rotated=rotated, cooperation=NONE if paper else Cooperation())
    return factory


def _orca(nudged: bool = True):
    """ORCA with RVO2's symmetry-breaking nudge of the preferred velocities (``orca``), or
    without it (``orca-symmetric``: a perfectly symmetric crowd stays symmetric)."""
    def factory(world: WorldSpec, params: str | None = None) -> Controller:
        if importlib.util.find_spec("pyrvo") is None:  # an optional extra
            raise ValueError("the orca controller needs pyrvo: pip install -e '.[orca]'")
        from fepf_pymunk.controllers.orca import OrcaParams, OrcaPilot
        if params is not None:
            raise ValueError("--params is for the fuzzy controllers")
        return OrcaPilot() if nudged else OrcaPilot(OrcaParams(perturbation=0.0), name="orca-symmetric")
    return factory


CONTROLLERS: dict[str, Factory] = {
    "direct": lambda world, params=None: Direct(),
    "apf": _potential(rotated=False),
    "epf": _potential(rotated=True),
    "apf-paper": _potential(rotated=False, paper=True),
    "epf-paper": _potential(rotated=True, paper=True),
    "fepf": _fepf(),
    "fepf1": _fepf("fepf1"),
    "fepf1-nocrowd": _fepf("fepf1-nocrowd"),
    "fepf2": _fepf("fepf2"),
    "fepf-handset": _fepf("fepf-handset"),
    "fepf1-paper": _fepf("fepf1-paper"),
    "fepf2-paper": _fepf("fepf2-paper"),
    "fepf1-clutter": _fepf("fepf1-clutter"),
    "fepf2-clutter": _fepf("fepf2-clutter"),
    "fepf1-crowd": _fepf("fepf1-crowd"),
    "fepf2-crowd": _fepf("fepf2-crowd"),
    "orca": _orca(),
    "orca-symmetric": _orca(nudged=False),
}


def make_controller(name: str, world: WorldSpec, params: str | None = None) -> Controller:
    """Build a controller by name: one of ours (``CONTROLLERS``), a plugin registered in the
    entry-point group ``fepf_pymunk.controllers``, or ``package.module:factory``
    (``controllers.plugins``; docs/extending.md); any of them ``NAME+track`` flown on tracked
    states and ``NAME+shield`` with the safety filter (both: ``NAME+track+shield``).
    Controllers are deterministic functions of the observation: randomness (a seed's
    Generator) belongs to the world and the loop."""
    from fepf_pymunk.controllers.plugins import build_plugin, load_factory
    from fepf_pymunk.simulation.shield import SUFFIX, Shielded
    from fepf_pymunk.simulation.tracking import SUFFIX as TRACK
    from fepf_pymunk.simulation.tracking import Tracked
    name = canonical_name(name)
    if name.endswith(SUFFIX):   # the controller with the safety filter between it and the actuators
        return Shielded(make_controller(name[:-len(SUFFIX)], world, params))
    if name.endswith(TRACK):   # the controller (and its filter) on the tracker's estimates
        return Tracked(make_controller(name[:-len(TRACK)], world, params))
    if name in CONTROLLERS:
        return CONTROLLERS[name](world, params=params)
    if navground.is_navground(name):   # navground's behaviours (the navground extra; controllers/navground.py)
        return navground.make(name, world, params)
    factory = load_factory(name)
    if factory is None:
        raise ValueError(f"unknown controller '{name}' ({known()}; any of them{TRACK} on tracked states, "
                         f"{SUFFIX} with the safety filter)")
    return build_plugin(name, factory, world, params)


def _split(name: str) -> tuple[str, bool, bool]:
    """(the controller a name builds on, whether it ends in +track, in +shield), the
    suffixes in either order."""
    from fepf_pymunk.simulation.shield import SUFFIX
    from fepf_pymunk.simulation.tracking import SUFFIX as TRACK
    track = shield = False
    while True:
        if name.endswith(SUFFIX) and not shield:
            name, shield = name[:-len(SUFFIX)], True
        elif name.endswith(TRACK) and not track:
            name, track = name[:-len(TRACK)], True
        else:
            return name, track, shield


def exists(name: str) -> bool:
    """Whether a controller name (without +track / +shield) can be built: ours, navground's
    (``navground:NAME``, checked against navground's registry: a NavgroundError says why
    not), or a plugin that imports (a broken one raises its own PluginError)."""
    from fepf_pymunk.controllers.plugins import load_factory
    if name in CONTROLLERS:
        return True
    if navground.is_navground(name):
        navground.check(name)
        return True
    return load_factory(name) is not None


def base_name(name: str) -> str:
    """The controller a name builds on, without ``+track`` and ``+shield``."""
    return _split(name)[0]


def canonical_name(name: str) -> str:
    """One spelling of each name: NAME, NAME+track, NAME+shield, NAME+track+shield."""
    from fepf_pymunk.simulation.shield import SUFFIX
    from fepf_pymunk.simulation.tracking import SUFFIX as TRACK
    base, track, shield = _split(name)
    return base + (TRACK if track else "") + (SUFFIX if shield else "")


def known() -> str:
    """The controllers a name may be, for messages: ours, the registered plugins, a path."""
    from fepf_pymunk.controllers.plugins import registered
    plugins = sorted(registered())
    return (f"choose from {', '.join(CONTROLLERS)}" + (f", the plugins {', '.join(plugins)}" if plugins else "")
            + ", navground:BEHAVIOUR (the navground extra) or package.module:factory")


__all__ = ["CONTROLLERS", "Controller", "Observation", "known", "make_controller", "steer_force"]
