"""The pymunk airspace: UAVs as dynamic circles, obstacles as static shapes of their true
geometry, a velocity cap in each body's velocity function, and a contact log.

Mass and force: every UAV has mass ``UAV_MASS_KG`` and infinite moment (it does not
spin); controllers' forces are in newtons, so with 1 kg a force is also the
acceleration in m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch as batch
from pymunk._chipmunk import lib as _cp  # the compiled Chipmunk pymunk itself calls

from fepf_pymunk.geometry import triangulate
from fepf_pymunk.world import WorldSpec

UAV_MASS_KG = 1.0             # [kg] a small commercial quadcopter
MAX_SUBSTEP_TRAVEL_M = 0.1    # [m] a UAV moves at most this far per physics substep (no tunnelling)
UAV_TYPE, OBSTACLE_TYPE = 1, 2  # pymunk collision types
_FIELDS = batch.BodyFields.BODY_ID | batch.BodyFields.POSITION | batch.BodyFields.VELOCITY


@dataclass(frozen=True)
class Contact:
    """A contact that began: two shapes started touching (a result, not a crash)."""

    time: float   # [s]
    a: str        # UAV name
    b: str        # other UAV's or obstacle's name
    a_index: int  # UAV index
    b_index: int  # UAV index, or -1 - obstacle index for an obstacle


def _speed_limit(speed: float):
    """Chipmunk's own velocity integration, then the cap. It runs once per body per
    substep, so it talks to Chipmunk directly (pymunk's ``lib``) instead of through
    ``Vec2d`` properties: the same arithmetic as ``update_velocity`` + ``velocity`` +
    ``Vec2d.length`` + ``v * k``, bit for bit (tested), in half the time."""
    update, get, set_ = _cp.cpBodyUpdateVelocity, _cp.cpBodyGetVelocity, _cp.cpBodySetVelocity
    sqrt = math.sqrt

    def velocity_func(body: pymunk.Body, gravity, damping, dt):
        b = body._body
        update(b, gravity, damping, dt)
        v = get(b)
        x, y = v.x, v.y
        norm = sqrt(x**2 + y**2)
        if norm > speed:
            k = speed / norm
            set_(b, (x * k, y * k))
    return velocity_func


class AirSpace:
    """One fresh, unthreaded pymunk.Space per run, so runs are independent."""

    def __init__(self, world: WorldSpec, max_substep_travel: float = MAX_SUBSTEP_TRAVEL_M):
        self.world = world
        self.time = 0.0
        self.space = pymunk.Space(threaded=False)
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        fastest = max(u.speed for u in world.uavs)
        self.substeps = max(1, math.ceil(fastest * world.dt / max_substep_travel))
        self.contacts: list[Contact] = []
        self._names = [u.name for u in world.uavs]
        self._control_steps = 0
        self._owner: dict[pymunk.Shape, int] = {}   # shape -> UAV index, or -1 - obstacle index
        self._touching: dict[tuple[int, int], int] = {}
        n = len(world.uavs)
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        self.active = np.ones(n, dtype=bool)
        for i, u in enumerate(world.uavs):
            body = pymunk.Body(UAV_MASS_KG, math.inf)
            body.position = u.start
            body.velocity_func = _speed_limit(u.speed)
            shape = pymunk.Circle(body, u.radius)
            shape.collision_type = UAV_TYPE
            shape.elasticity = 0.0
            shape.friction = 0.0
            self.space.add(body, shape)
            self.bodies.append(body)
            self.shapes.append(shape)
            self._owner[shape] = i
        for k, o in enumerate(world.obstacles):
            for shape in self._obstacle_shapes(o):
                shape.collision_type = OBSTACLE_TYPE
                shape.elasticity = 0.0
                shape.friction = 0.0
                self.space.add(shape)
                self._owner[shape] = -1 - k
        self.space.on_collision(UAV_TYPE, UAV_TYPE, begin=self._begin, separate=self._separate)
        self.space.on_collision(UAV_TYPE, OBSTACLE_TYPE, begin=self._begin, separate=self._separate)
        ids = np.array([b.id for b in self.bodies], dtype=np.uint64)
        self._id_order = np.argsort(ids)
        self._ids_sorted = ids[self._id_order]
        layout = batch.get_body_layout(_FIELDS)
        self._stride = layout.float_stride
        self._pos_col = layout[batch.BodyFields.POSITION][0]
        self._vel_col = layout[batch.BodyFields.VELOCITY][0]
        self._buffer = batch.Buffer()
        self._force_buffer = batch.Buffer()
        self._rows = np.zeros(0, dtype=int)
        self.positions = np.array([u.start for u in world.uavs], dtype=float)
        self.velocities = np.zeros((n, 2))
        self.read_state()

    def _obstacle_shapes(self, o) -> list[pymunk.Shape]:
        static = self.space.static_body
        if o.kind == "circle":
            return [pymunk.Circle(static, o.radius, offset=o.center)]
        outline = o.outline()
        if o.kind == "points":  # a point cloud is its convex hull
            return [pymunk.Poly(static, [tuple(p) for p in outline])]
        return [pymunk.Poly(static, [tuple(p) for p in tri]) for tri in triangulate(outline)]

    # --- contacts -------------------------------------------------------------
    def _key(self, arbiter: pymunk.Arbiter) -> tuple[int, int]:
        a, b = (self._owner[s] for s in arbiter.shapes)
        if a < 0 or (b >= 0 and b < a):
            a, b = b, a
        return a, b

    def _begin(self, arbiter: pymunk.Arbiter, space, data) -> None:
        key = self._key(arbiter)
        count = self._touching.get(key, 0)
        self._touching[key] = count + 1
        if count == 0:  # a concave obstacle's pieces count as one obstacle
            a, b = key
            other = self._names[b] if b >= 0 else self.world.obstacles[-1 - b].name
            self.contacts.append(Contact(self.time, self._names[a], other, a, b))

    def _separate(self, arbiter: pymunk.Arbiter, space, data) -> None:
        key = self._key(arbiter)
        self._touching[key] = self._touching.get(key, 1) - 1

    # --- state and forces -----------------------------------------------------
    def read_state(self) -> None:
        """Positions and velocities of every active UAV in one batch call."""
        self._buffer.clear()
        batch.get_space_bodies(self.space, _FIELDS, self._buffer)
        ids = np.frombuffer(self._buffer.int_buf(), dtype=np.uintp).astype(np.uint64)
        vals = np.frombuffer(self._buffer.float_buf(), dtype=float).reshape(-1, self._stride)
        where = np.searchsorted(self._ids_sorted, ids)
        where = np.minimum(where, len(self._ids_sorted) - 1)
        known = self._ids_sorted[where] == ids           # the static body is not a UAV
        rows = np.full(len(ids), -1)
        rows[known] = self._id_order[where[known]]
        self._rows = rows
        own = rows >= 0
        self.positions[rows[own]] = vals[own, self._pos_col:self._pos_col + 2]
        self.velocities[rows[own]] = vals[own, self._vel_col:self._vel_col + 2]

    def step(self, forces: np.ndarray, dt: float) -> None:
        """Hold the forces for one control period, in ``substeps`` physics steps."""
        ordered = np.zeros((len(self._rows), 2))
        own = self._rows >= 0
        ordered[own] = forces[self._rows[own]]
        ordered = np.ascontiguousarray(ordered)
        self._force_buffer.set_float_buf(ordered.tobytes())
        h = dt / self.substeps
        start = self._control_steps * dt
        for s in range(self.substeps):
            self.time = start + s * h  # contacts that begin in this substep carry its start time
            # pymunk clears forces after every step, so they are set again each substep
            batch.set_space_bodies(self.space, batch.BodyFields.FORCE, self._force_buffer)
            self.space.step(h)
        self._control_steps += 1
        self.time = self._control_steps * dt
        self.read_state()

    def park(self, i: int) -> None:
        """Take an arrived UAV out of the airspace: it is no longer an obstacle to anyone."""
        if self.active[i]:
            self.active[i] = False
            self.velocities[i] = 0.0
            self.space.remove(self.bodies[i], self.shapes[i])
            # the space's body order changed: map the batch rows again, or the next step would
            # hand the parked UAV's force row to whichever body took its place
            self.read_state()
