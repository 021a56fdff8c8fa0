"""FEPF (Sec. 3.1): the EPF's directions with magnitudes from two Mamdani systems.

m_a = FIS-1(GOALDIST, VELDIFF) and m_r = FIS-2(OBSDIST, ANGDIFF) per obstacle in range,
Eqs. (6)-(7), summed as Eq. (5), with symmetric blocking (Sec. 3.2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fepf_pymunk.controllers.blocking import BlockingPair, blocking_pairs
from fepf_pymunk.controllers.cooperation import NONE, Cooperation
from fepf_pymunk.controllers.fields import (
    KIND_MERGED,
    KIND_UAV,
    Interactions,
    blocking_users,
    field_to_force,
    find_interactions,
    static_fade,
    total_field,
)
from fepf_pymunk.controllers.kernel import (
    F_TOGO,
    PER_CALL_DRAG,
    PER_CALL_FLAGS,
    PER_CALL_SENSING,
    KernelData,
    fepf_forces,
)
from fepf_pymunk.fuzzy.engine import MamdaniFIS
from fepf_pymunk.fuzzy.genome import attractive_fis, influence_range, repulsive_fis
from fepf_pymunk.fuzzy.params import FepfParams
from fepf_pymunk.simulation.step import Decisions, Observation
from fepf_pymunk.world.geometry import norm2
from fepf_pymunk.world.spec import WorldSpec


def fis_inputs_attractive(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """GOALDIST = centre-to-goal distance (along the route when the flight is routed:
    ``Observation.goal_distance``) minus the UAV's radius; VELDIFF = the speed of the UAV
    relative to its (static) goal."""
    to_goal = norm2(obs.goals - obs.positions) if obs.goal_distance is None else obs.goal_distance
    goal = np.maximum(to_goal - obs.radii, 0.0)
    return goal, norm2(obs.velocities)


@dataclass(frozen=True)
class Fepf:
    fis1: MamdaniFIS
    fis2: MamdaniFIS
    reach: float                 # [m] OBSDIST beyond which FIS-2 gives exactly 0
    threshold: float             # tau [m]
    blocking: tuple[BlockingPair, ...] = ()
    name: str = "fepf"
    params: FepfParams | None = field(default=None, repr=False, compare=False)
    kernel: KernelData | None = field(default=None, repr=False, compare=False)  # compiled step for this world
    passable: bool = False       # blocking that never covers a UAV's line to its goal (world.blocking)
    cooperation: Cooperation = NONE   # how another UAV pushes (the parameter file's design: cooperation.py)

    @classmethod
    def build(cls, world: WorldSpec, params: FepfParams, name: str = "fepf",
              symmetric_blocking: bool = True, cooperation: Cooperation | None = None) -> "Fepf":
        """The FEPF of ``params`` for ``world``; ``cooperation``: the crowd rules' parameters
        when the design names them (default: cooperation.py's), or to fly others (tuning)."""
        tau = params.threshold_m
        pairs = blocking_pairs(world, 2 * (world.max_radius + tau)) if symmetric_blocking else ()
        fis1, reach = attractive_fis(params.genome), influence_range(params.genome)
        fis2 = repulsive_fis(params.genome, params.design.repulsive_max)
        passable = world.blocking == "passable"
        if cooperation is None:   # the crowd rules at this FEPF's own threshold (Cooperation.for_threshold)
            cooperation = Cooperation().for_threshold(tau) if params.design.cooperation == "crowd" else NONE
        kernel = KernelData.build(world.steering_set, fis1, fis2, reach, tau, pairs, world.max_radius,
                                  capacity=len(world.uavs), goal_fade=params.design.goal_fade, passable=passable,
                                  cooperation=cooperation)
        return cls(fis1, fis2, reach, tau, pairs, name, params, kernel, passable, cooperation)

    def interactions(self, obs: Observation) -> Interactions:
        coop = self.cooperation
        uav_reach = max(self.reach, coop.uav_reach(obs.velocities)) if coop.on and len(obs.speeds) else None
        return find_interactions(obs, self.reach, threshold=self.threshold, blocking=self.blocking,
                                 passable=self.passable, uav_reach=uav_reach)

    def __call__(self, obs: Observation) -> np.ndarray:
        """The compiled step (controllers/kernel.py) over the obstacles the controller was
        built for; ``reference`` is the same step composed in numpy (tested equal)."""
        k = self.kernel
        if k is None:
            raise ValueError("this Fepf has no compiled step: make it with Fepf.build(world, params)")
        if obs.obstacles is not k.obstacles:
            raise ValueError("the observation's obstacles are not the world this Fepf was built for "
                             "(Fepf.build it for that world, or call Fepf.reference)")
        # the result array is allocated here, not in numba: boxing an array a compiled
        # function returns cost more than this, measured in the 14-UAV flight loop
        n = len(obs.positions)
        out = np.empty((n, 2))
        k.per_call[PER_CALL_SENSING] = obs.sensing_range   # the constants a call sets from its observation
        k.per_call[PER_CALL_DRAG] = obs.drag
        routed = obs.goal_distance is not None
        k.per_call[PER_CALL_FLAGS] = k.flags | (F_TOGO if routed else 0)
        tables = k.tables if n <= k.capacity else k.larger_tables(n)
        if routed:
            togo = k.togo(tables, n)
            togo[0] = obs.goal_distance
            togo[1] = self.threshold if obs.route_clearance is None else obs.route_clearance
        fepf_forces(obs.positions, obs.velocities, obs.radii, obs.speeds, obs.masses, obs.goals,
                    obs.active, tables, out)
        return out

    def reference(self, obs: Observation) -> np.ndarray:
        """The step composed in numpy (interactions as flat arrays, sorted, summed with
        bincount) from the same formulas: what the compiled composition is tested against."""
        goal, vel = fis_inputs_attractive(obs)
        m_a = self.fis1(goal, vel)
        inter = self.interactions(obs)
        m_r = np.maximum(self.fis2(inter.clearance, inter.angdiff), 0.0)
        fade = static_fade(obs, inter, self.threshold, self.goal_fade, self.blocking)
        if fade is not None:
            m_r = m_r * fade
        return field_to_force(obs, total_field(obs, m_a, inter, m_r, rotated=True, cooperation=self.cooperation))

    @property
    def goal_fade(self) -> bool:
        return self.params is not None and self.params.design.goal_fade

    @property
    def ellipses(self) -> tuple:
        return tuple(pair.ellipse for pair in self.blocking)

    def decisions(self, obs: Observation, follow: int | None) -> Decisions:
        """step.Explaining: the blocking pairs some UAV steers by as one ellipse, and the
        followed UAV's rules (None when it has parked)."""
        merged = tuple(b for b, pair in enumerate(self.blocking)
                       if len(blocking_users(obs, pair, self.reach, self.threshold, self.passable)[0]))
        rules = self.explain(obs, follow) if follow is not None and obs.active[follow] else None
        return Decisions(merged, rules)

    def explain(self, obs: Observation, uav: int) -> dict:
        """Why UAV ``uav`` does what it does at this step: every rule's firing strength."""
        goal, vel = fis_inputs_attractive(obs)
        w1 = self.fis1.fire(goal[uav:uav + 1], vel[uav:uav + 1])[0]
        inter = self.interactions(obs)
        rows = np.flatnonzero(inter.uav == uav)
        w2 = self.fis2.fire(inter.clearance[rows], inter.angdiff[rows])
        m_r = np.maximum(self.fis2(inter.clearance[rows], inter.angdiff[rows]), 0.0)
        fade = static_fade(obs, inter, self.threshold, self.goal_fade, self.blocking)
        if fade is not None:
            m_r = m_r * fade[rows]
        texts1 = self.fis1.rule_texts("the attractive magnitude")
        texts2 = self.fis2.rule_texts("the repulsive magnitude")
        obstacles = []
        for n, row in enumerate(rows):
            kind, other = inter.kind[row], inter.other[row]
            if kind == KIND_UAV:
                label = f"UAV {other}"
            elif kind == KIND_MERGED:
                pair = self.blocking[other]
                label = f"merged ellipse of obstacles {pair.first} and {pair.second}"
            else:
                label = f"obstacle {obs.obstacles.names[other]}"
            obstacles.append({"obstacle": label, "ellipse": int(other) if kind == KIND_MERGED else None,
                              "OBSDIST": float(inter.clearance[row]),
                              "ANGDIFF": float(inter.angdiff[row]), "m_r": float(m_r[n]),
                              "rules": [(t, float(s)) for t, s in zip(texts2, w2[n])]})
        return {"uav": uav, "time": float(obs.time), "GOALDIST": float(goal[uav]), "VELDIFF": float(vel[uav]),
                "m_a": float(self.fis1(goal[uav:uav + 1], vel[uav:uav + 1])[0]),
                "attractive_rules": [(t, float(s)) for t, s in zip(texts1, w1)],
                "obstacles": obstacles}
