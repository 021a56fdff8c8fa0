"""navground's behaviours as controllers here (issue 32): ``navground:NAME`` for every
behaviour navground registers (HL, ORCA, HRVO, SocialForce, Dummy, ...), an optional extra
(``pip install fepf-pymunk[navground]``). Only this module imports navground.

Each flight keeps a shadow ``navground.sim.World`` of omnidirectional agents, one a UAV,
with the UAV's radius and speed limit, the world's obstacles (circles as discs, every
other shape as the line segments of its true outline, the region's edge walls as walls)
and a state estimation bounded by the world's sensing range. Each control step the
agents take the observed positions and velocities (what the UAVs see: the sensing's
noise and delay are the observation's), head for the observed goals (a routed flight's
next route point), and one C++ call (``World.update_dry``) computes every agent's
command; the commanded velocity is the UAV's desired velocity, flown by the shared
autopilot (``base.steer_force``) on the pymunk bodies, so the filter, the tracker and
the air apply as to every force controller. A parked UAV is taken out of every agent's
sight (moved far outside the region, as pymunk takes it out of the airspace).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fepf_pymunk.controllers.base import steer_force
from fepf_pymunk.simulation.step import Observation
from fepf_pymunk.util.errors import InputError
from fepf_pymunk.world.spec import WorldSpec
from fepf_pymunk.world.thresholds import Uncertainty

PREFIX = "navground:"
GOAL_TOLERANCE_M = 0.1       # [m] a navground target point counts as reached this close (the loop decides arrival)
PARKED_AT_M = 1.0e7          # [m] where a parked UAV's agent waits, far beyond every sensing range
HORIZON_M = 20.0             # [m] how far an agent looks (navground's ``horizon``, 5 m by default: a UAV at 7 m/s
#                              would see a head-on pair 0.4 s before contact), or the sensing range when shorter
SAFETY_MARGIN_M = Uncertainty().tau1 / 2   # [m] navground's ``safety_margin``: half of tau1 a side, as pyrvo's ORCA
#                                            here keeps (orca.py: each radius grown by half the threshold)
COMMON = {"horizon": "float", "safety_margin": "float"}   # navground attributes settable like its properties
SEE_ALL_M = 1.0e6            # [m] the state estimation's range when the world senses without limit
MAX_ANGULAR_SPEED = 1.0e3    # [rad/s] omnidirectional agents never turn to move


class NavgroundError(InputError):
    """A navground behaviour name or property that cannot be used: one line, exit 2."""


def _navground():
    try:
        from navground import core, sim
    except ImportError:
        raise NavgroundError("controller", "navground", "needs the navground extra: "
                             "python -m pip install -e \".[navground]\"") from None
    return core, sim


def behaviours() -> list[str]:
    """Every behaviour navground registers (its own and its plugins'), by name."""
    core, sim = _navground()
    sim.load_plugins()
    return sorted(t for t in core.Behavior.types if t)


def is_navground(name: str) -> bool:
    return name.startswith(PREFIX)


BOOLEANS = {"1": True, "true": True, "yes": True, "on": True, "0": False, "false": False, "no": False, "off": False}


def _cast(value, type_name: str):
    if type_name == "bool":
        if isinstance(value, bool):
            return value
        word = str(value).strip().lower()
        if word not in BOOLEANS:
            raise ValueError(value)
        return BOOLEANS[word]
    if type_name == "int":
        return int(value)
    if type_name == "float":
        return float(value)
    return value


def parse_properties(text: str, behaviour: str, known: dict) -> dict:
    """``key=value,key=value`` -> {key: value} cast by each property's declared type
    (``known``: name -> navground's type name); an unknown key or a value of the wrong
    type is a NavgroundError naming it."""
    out: dict = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        if not sep:
            raise NavgroundError(f"{PREFIX}{behaviour}", item, "a property is written key=value")
        if key not in known:
            raise NavgroundError(f"{PREFIX}{behaviour}", key,
                                 f"no such property (it has: {', '.join(sorted(known)) or 'none'})")
        try:
            out[key] = _cast(value, known[key])
        except ValueError:
            raise NavgroundError(f"{PREFIX}{behaviour}", key, f"must be a {known[key]}, got {value!r}") from None
    return out


@dataclass
class NavgroundController:
    """One flight's navground behaviour (see the module docstring)."""

    behaviour: str
    properties: dict
    world: WorldSpec = field(repr=False)
    name: str = ""

    def __post_init__(self) -> None:
        self.name = self.name or PREFIX + self.behaviour
        self._core, self._sim = _navground()
        self._world: Any = None   # the shadow navground.sim.World, built at the first step
        self._agents: list = []
        self._desired = np.zeros((len(self.world.uavs), 2))
        self._goals = np.full((len(self.world.uavs), 2), np.nan)   # the targets the agents have (NaN: none yet)

    def _build(self, sensing: float) -> None:
        """The shadow world, at the first step (the observation says how far a UAV sees)."""
        core, sim = self._core, self._sim
        w = sim.World()
        sensing = sensing if math.isfinite(sensing) else SEE_ALL_M
        for u in self.world.uavs:
            b = core.Behavior.make_type(self.behaviour)
            b.radius = u.radius
            b.optimal_speed = u.speed
            b.horizon = min(HORIZON_M, sensing)
            b.safety_margin = SAFETY_MARGIN_M
            for key, value in self.properties.items():
                if key in COMMON:
                    setattr(b, key, value)
                else:
                    b.set(key, value)
            k = core.kinematics.OmnidirectionalKinematics(u.speed, MAX_ANGULAR_SPEED)
            estimation = sim.state_estimations.BoundedStateEstimation(range=float(sensing))
            a = sim.Agent(radius=u.radius, behavior=b, kinematics=k, state_estimations=[estimation])
            w.add_agent(a)
            self._agents.append(a)
        for o in self.world.obstacles:
            disc = o.disc()
            if disc is not None:
                w.add_obstacle(core.Disc(tuple(disc[0]), float(disc[1])))
                continue
            ring = np.asarray(o.outline(), dtype=float)
            for p, q in zip(ring, np.roll(ring, -1, axis=0)):
                w.add_wall(core.LineSegment(tuple(p), tuple(q)))
        self._world = w

    def __call__(self, obs: Observation) -> np.ndarray:
        core = self._core
        if self._world is None:
            self._build(obs.sensing_range)
        retarget = (obs.goals != self._goals).any(axis=1)   # a route's next point, or the first step
        for i, a in enumerate(self._agents):
            if obs.active[i]:
                a.position = (float(obs.positions[i, 0]), float(obs.positions[i, 1]))
                a.velocity = (float(obs.velocities[i, 0]), float(obs.velocities[i, 1]))
                if retarget[i]:
                    a.behavior.target = core.Target.Point((float(obs.goals[i, 0]), float(obs.goals[i, 1])),
                                                          GOAL_TOLERANCE_M)
                    self._goals[i] = obs.goals[i]
            else:
                a.position = (PARKED_AT_M + 10.0 * i, PARKED_AT_M)
                a.velocity = (0.0, 0.0)
        self._world.update_dry(float(obs.dt), advance_time=False)
        for i, a in enumerate(self._agents):
            v = a.get_last_cmd(core.Frame.absolute).velocity
            self._desired[i] = (v[0], v[1]) if obs.active[i] else (0.0, 0.0)
        return steer_force(self._desired, obs)


def check(name: str, params: str | None = None) -> tuple[str, dict]:
    """``navground:NAME`` (properties ``navground:NAME?key=value,...`` or ``params``, the
    same text) -> (behaviour, properties); a NavgroundError names what is wrong."""
    core, _ = _navground()
    behaviour, _, inline = name[len(PREFIX):].partition("?")
    available = behaviours()
    if behaviour not in available:
        raise NavgroundError("controller", name, f"navground has no behaviour {behaviour!r} "
                             f"(it has: {', '.join(available)})")
    known = {k: p.type_name for k, p in core.Behavior.type_properties.get(behaviour, {}).items()} | COMMON
    return behaviour, parse_properties(",".join(filter(None, (inline, params or ""))), behaviour, known)


def make(name: str, world: WorldSpec, params: str | None = None) -> NavgroundController:
    """The controller ``check`` reads from ``name``."""
    behaviour, props = check(name, params)
    return NavgroundController(behaviour, props, world, name=name)


__all__ = ["NavgroundController", "NavgroundError", "PREFIX", "behaviours", "check", "is_navground", "make"]
