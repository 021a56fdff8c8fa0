"""Controllers from outside the package (docs/extending.md): ``package.module:factory`` on
the command line, or a name another distribution registers in the entry-point group
``fepf_pymunk.controllers``. ``run``, ``compare``, the sweep, ``compare --worlds``, the
safety filter (``NAME+shield``) and the environment all build them through
``controllers.make_controller``.

A factory is called as ``factory(world)`` (or ``factory(world, params=...)`` with
``--params``) and returns a controller: a callable of an ``Observation`` returning the
(N, 2) forces [N] of a ``ForceController``, or a ``VelocityController``. A plugin that
cannot be imported, is not callable, or answers with the wrong shape or a NaN is one line
naming the plugin (``PluginError``, an ``InputError``: exit 2 on the command line).
"""

from __future__ import annotations

import importlib
from importlib import metadata

import numpy as np

from fepf_pymunk.simulation.step import Observation, VelocityController
from fepf_pymunk.util.errors import InputError

ENTRY_POINT_GROUP = "fepf_pymunk.controllers"


class PluginError(InputError):
    """A plugin controller that cannot be built or answered badly: ``source`` names it."""


def is_path(name: str) -> bool:
    """``package.module:factory``: a plugin named by where it lives."""
    return ":" in name


def registered() -> dict[str, metadata.EntryPoint]:
    """The controllers other installed distributions register (entry-point name -> entry point)."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def load_factory(name: str):
    """The factory of a plugin named ``module:attr`` or registered as ``name``; None when
    ``name`` is neither (the caller reports an unknown name)."""
    if is_path(name):
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:   # whatever the plugin's import raises: its own error, one line
            raise PluginError(f"plugin {name}", "import", f"{type(exc).__name__}: {exc}") from None
        try:
            factory = getattr(module, attr)
        except AttributeError:
            raise PluginError(f"plugin {name}", "factory", f"module {module_name!r} has no {attr!r}") from None
    else:
        entry = registered().get(name)
        if entry is None:
            return None
        try:
            factory = entry.load()
        except Exception as exc:
            raise PluginError(f"plugin {name}", "import", f"{type(exc).__name__}: {exc}") from None
    if not callable(factory):
        raise PluginError(f"plugin {name}", "factory", f"{factory!r} is not callable")
    return factory


def build_plugin(name: str, factory, world, params: str | None = None):
    """The plugin's controller for ``world``, wrapped so that a bad answer is one line."""
    try:
        controller = factory(world) if params is None else factory(world, params=params)
    except InputError:
        raise
    except Exception as exc:
        raise PluginError(f"plugin {name}", "factory", f"{type(exc).__name__}: {exc}") from None
    if isinstance(controller, VelocityController):   # brings its own engine: checked by it
        return controller
    if not callable(controller):
        raise PluginError(f"plugin {name}", "factory", f"returned {controller!r}, not a controller")
    return Checked(controller, name)


class Checked:
    """A plugin's force-level controller, each answer checked: an (N, 2) array of finite
    forces. It answers as the controller it wraps (``name`` is the plugin's)."""

    def __init__(self, inner, name: str):
        self.inner = inner
        self.name = getattr(inner, "name", None) or name
        self._plugin = name

    def __call__(self, obs: Observation) -> np.ndarray:
        try:
            forces = np.asarray(self.inner(obs), dtype=float)
        except Exception as exc:
            raise PluginError(f"plugin {self._plugin}", "forces", f"{type(exc).__name__}: {exc}") from None
        n = len(obs.positions)
        if forces.shape != (n, 2):
            raise PluginError(f"plugin {self._plugin}", "forces",
                              f"returned shape {forces.shape}, expected ({n}, 2): one force [N] per UAV")
        if not np.isfinite(forces[obs.active]).all():
            raise PluginError(f"plugin {self._plugin}", "forces",
                              f"returned a non-finite force at t = {obs.time:g} s")
        return forces

    def __getattr__(self, name):   # threshold, ...: the plugin's own
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


__all__ = ["ENTRY_POINT_GROUP", "Checked", "PluginError", "build_plugin", "is_path", "load_factory", "registered"]
