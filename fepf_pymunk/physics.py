"""The pymunk airspace: UAVs as dynamic circles, obstacles as static shapes of their true
geometry, a speed limit for every body at every substep, and a contact log.

Mass and force: every UAV has mass ``UAV_MASS_KG`` and infinite moment (it does not
spin); controllers' forces are in newtons, so with 1 kg a force is also the
acceleration in m/s^2.

The speed limit without a Python call per body per substep (docs/simulation.md): a
force held for one control period moves a free body's velocity along a straight line,
v_s = v_0 + s h F / m, the arithmetic Chipmunk does. ``first_capped_substep`` replays it
for every body at once (compiled) and finds the first substep whose velocity would be
over its limit; nothing is done for substeps before it. From that substep on, and in
every substep while a contact is on (an impulse can push a body past its limit), the
velocities are read, clamped and written back in one batch call each. For the autopilot
(v_desired inside the speed disc, v inside it too) the line stays in the disc, so the
clamp runs only at contacts and where rounding puts a velocity an ulp over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pymunk
import pymunk.batch as batch
from numba import njit
from pymunk._chipmunk import lib as _cp  # the compiled Chipmunk pymunk itself calls

from fepf_pymunk.geometry import triangulate
from fepf_pymunk.world import WorldSpec

UAV_MASS_KG = 1.0             # [kg] a small commercial quadcopter
MAX_SUBSTEP_TRAVEL_M = 0.1    # [m] a UAV moves at most this far per physics substep (no tunnelling)
UAV_TYPE, OBSTACLE_TYPE = 1, 2  # pymunk collision types
SPEED_CAPS = ("batch", "callback")  # how the speed limit is applied (AirSpace's speed_cap)
_STATE = batch.BodyFields.POSITION | batch.BodyFields.VELOCITY


@dataclass(frozen=True)
class Contact:
    """A contact that began: two shapes started touching (a result, not a crash)."""

    time: float   # [s]
    a: str        # UAV name
    b: str        # other UAV's or obstacle's name
    a_index: int  # UAV index
    b_index: int  # UAV index, or -1 - obstacle index for an obstacle


@njit(cache=True, _nrt=False)
def _over(x, y, limit, two):
    """The cap's test, sqrt(x**2 + y**2) > limit, as Python computes it: ``x**2`` is libm's
    pow(x, 2.0), which can differ from x * x in the last bit. ``two`` is 2.0 passed in at
    run time, so the compiler keeps the pow call instead of turning it into x * x; it is
    only called within a rounding margin of the limit, where the two could disagree."""
    sq = x * x + y * y
    lim = limit * limit
    if sq < lim * (1.0 - 1e-12):
        return False
    if sq > lim * (1.0 + 1e-12):
        return True
    return math.sqrt(math.pow(x, two) + math.pow(y, two)) > limit


@njit(cache=True, _nrt=False)
def first_capped_substep(velocities, forces, inv_mass, h, substeps, speeds, two):
    """The first substep (0-based) after whose velocity update some body would be over its
    speed limit, or ``substeps`` if none: Chipmunk's update v += (F m^-1) h replayed with
    the same operations, and the limit tested exactly as the cap tests it (``_over``)."""
    first = substeps
    for i in range(velocities.shape[0]):
        vx, vy = velocities[i, 0], velocities[i, 1]
        ax, ay = (forces[i, 0] * inv_mass) * h, (forces[i, 1] * inv_mass) * h
        limit = speeds[i]
        for s in range(min(first, substeps)):
            vx = vx + ax
            vy = vy + ay
            if _over(vx, vy, limit, two):
                first = s
                break
    return first


@njit(cache=True, _nrt=False)
def clamp_speeds(velocities, speeds, two) -> int:
    """Scale every velocity over its limit back onto it, in place, with the cap's arithmetic
    (v * (speed / sqrt(x**2 + y**2))); returns how many were scaled."""
    changed = 0
    for i in range(velocities.shape[0]):
        x, y = velocities[i, 0], velocities[i, 1]
        if _over(x, y, speeds[i], two):
            k = speeds[i] / math.sqrt(math.pow(x, two) + math.pow(y, two))
            velocities[i, 0] = x * k
            velocities[i, 1] = y * k
            changed += 1
    return changed


def _speed_limit(speed: float):
    """The reference cap: Chipmunk's velocity integration, then the cap, in a Python
    velocity function called once per body per substep (``speed_cap="callback"``). It
    talks to Chipmunk directly (pymunk's ``lib``) instead of through ``Vec2d``
    properties: the same arithmetic as ``update_velocity`` + ``velocity`` +
    ``Vec2d.length`` + ``v * k``, bit for bit (tested)."""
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


class _BatchCalls:
    """pymunk's batch calls and its step, made once per control step or substep with the
    call data built once per flight.

    ``pymunk.batch.set_space_bodies`` and ``Space.step`` are thin Python wrappers around
    the compiled functions below (``cpSpaceEachBody`` with pymunk's own batch iterators,
    ``cpSpaceStep``); each builds its call data again on every call, which costs more
    than the call at 14 UAVs. Here the data is built once. What ``Space.step`` adds around
    ``cpSpaceStep`` (a lock against adding or removing bodies in callbacks, which ours never
    do, and the release of removed shapes, which the airspace keeps anyway) is not needed.
    Falls back to the public calls if pymunk's internals are not what they were (tested to
    give the same trajectories bit for bit)."""

    def __init__(self, space: pymunk.Space, force_buffer: batch.Buffer, velocity_buffer: batch.Buffer,
                 read_buffer: batch.Buffer):
        self.space, self.force_buffer, self.velocity_buffer, self.read_buffer = \
            space, force_buffer, velocity_buffer, read_buffer
        self._view = None
        try:
            from pymunk._chipmunk import ffi
            self._lib, self._cp_space = _cp, space._space

            def data(fields, buffer):
                d = ffi.new("pmBatchedData *")
                d.fields, d.floatArray, d.intArray = fields.value, buffer._float_arr, buffer._int_arr
                return d
            self._set_iter = ffi.addressof(_cp, "pmSpaceBodySetIteratorFuncBatched")
            self._get_iter = ffi.addressof(_cp, "pmSpaceBodyGetIteratorFuncBatched")
            self._force_data = data(batch.BodyFields.FORCE, force_buffer)
            self._velocity_data = data(batch.BodyFields.VELOCITY, velocity_buffer)
            self._read_data = data(_STATE, read_buffer)
            self._force_array, self._velocity_array = force_buffer._float_arr, velocity_buffer._float_arr
            self._read_array = read_buffer._float_arr
            self.raw = True
        except (AttributeError, ImportError, TypeError):  # pymunk changed: the public calls
            self.raw = False

    def set_forces(self) -> None:
        if self.raw:
            self._force_array.num = 0  # the iterator reads row after row from here
            self._lib.cpSpaceEachBody(self._cp_space, self._set_iter, self._force_data)
        else:
            batch.set_space_bodies(self.space, batch.BodyFields.FORCE, self.force_buffer)

    def set_velocities(self) -> None:
        if self.raw:
            self._velocity_array.num = 0
            self._lib.cpSpaceEachBody(self._cp_space, self._set_iter, self._velocity_data)
        else:
            batch.set_space_bodies(self.space, batch.BodyFields.VELOCITY, self.velocity_buffer)

    def step(self, h: float) -> None:
        if self.raw:
            self._lib.cpSpaceStep(self._cp_space, h)
        else:
            self.space.step(h)

    def read(self, stride: int) -> np.ndarray:
        """Positions and velocities of every body (rows), a view of pymunk's own buffer."""
        if not self.raw:
            self.read_buffer.clear()
            batch.get_space_bodies(self.space, _STATE, self.read_buffer)
            return np.frombuffer(self.read_buffer.float_buf(), dtype=float).reshape(-1, stride)
        arr = self._read_array
        arr.num = 0  # Buffer.clear: the iterator appends from here
        self._lib.cpSpaceEachBody(self._cp_space, self._get_iter, self._read_data)
        if self._view is None or self._view_ptr != arr.arr:  # pymunk grew its array: view it again
            self._view_ptr = arr.arr
            self._view = np.frombuffer(self.read_buffer.float_buf(), dtype=float).reshape(-1, stride)
        return self._view


class AirSpace:
    """One fresh, unthreaded pymunk.Space per run, so runs are independent.

    ``speed_cap``: ``"batch"`` (the default: the cap replayed and applied in batch calls,
    see the module docstring) or ``"callback"`` (the reference: a Python velocity function
    per body, every substep). ``on_substep(air, s)``, if given, is called after every
    physics substep, for tests that watch every substep.
    """

    def __init__(self, world: WorldSpec, max_substep_travel: float = MAX_SUBSTEP_TRAVEL_M,
                 speed_cap: str = "batch", on_substep: Callable[["AirSpace", int], None] | None = None):
        if speed_cap not in SPEED_CAPS:
            raise ValueError(f"speed_cap must be one of {', '.join(SPEED_CAPS)}, got {speed_cap!r}")
        self.world = world
        self.time = 0.0
        self.space = pymunk.Space(threaded=False)
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        self.speeds = np.array([u.speed for u in world.uavs], dtype=float)
        self.substeps = max(1, math.ceil(float(self.speeds.max()) * world.dt / max_substep_travel))
        self.speed_cap = speed_cap
        self.on_substep = on_substep
        self.contacts: list[Contact] = []
        self.clamped_substeps = 0   # substeps that needed the batch clamp (contacts, rounding)
        self._names = [u.name for u in world.uavs]
        self._control_steps = 0
        self._owner: dict[pymunk.Shape, int] = {}   # shape -> UAV index, or -1 - obstacle index
        self._touching: dict[tuple[int, int], int] = {}
        self._pairs_touching = 0    # pairs with at least one piece touching: impulses may act
        n = len(world.uavs)
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        self.active = np.ones(n, dtype=bool)
        self.n_active = n
        for i, u in enumerate(world.uavs):
            body = pymunk.Body(UAV_MASS_KG, math.inf)
            body.position = u.start
            if speed_cap == "callback":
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
        rows = self._check_body_order()
        # batch buffers: forces and clamped velocities are written from arrays we own, one
        # row per body of the space (the UAVs, then the static body: a zero row)
        self._force_rows = np.zeros((rows, 2))
        self._forces = self._force_rows[:n]
        self._force_buffer = batch.Buffer()
        self._force_buffer.set_float_buf(self._force_rows)
        self._velocity_all = np.zeros((rows, 2))
        self._velocity_rows = self._velocity_all[:n]
        self._velocity_buffer = batch.Buffer()
        self._velocity_buffer.set_float_buf(self._velocity_all)
        self._read_buffer = batch.Buffer()
        self._calls = _BatchCalls(self.space, self._force_buffer, self._velocity_buffer, self._read_buffer)
        layout = batch.get_body_layout(_STATE)
        self._stride = layout.float_stride
        self._pos_col = layout[batch.BodyFields.POSITION][0]
        self._vel_col = layout[batch.BodyFields.VELOCITY][0]
        self._parked: list[int] = []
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

    def _check_body_order(self) -> int:
        """Batch calls list the UAVs in the order they were added (no body is ever removed:
        parking removes only the shape), then the static body; so batch row i is UAV i.
        Returns the number of rows."""
        buf = batch.Buffer()
        batch.get_space_bodies(self.space, batch.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).astype(np.uint64).tolist()
        if ids[:len(self.bodies)] != [b.id for b in self.bodies] or \
                any(i != self.space.static_body.id for i in ids[len(self.bodies):]):
            raise RuntimeError("pymunk's batch order is not the order the UAVs were added in")
        return len(ids)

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
            self._pairs_touching += 1
            a, b = key
            other = self._names[b] if b >= 0 else self.world.obstacles[-1 - b].name
            self.contacts.append(Contact(self.time, self._names[a], other, a, b))

    def _separate(self, arbiter: pymunk.Arbiter, space, data) -> None:
        key = self._key(arbiter)
        count = self._touching.get(key, 1) - 1
        self._touching[key] = count
        if count == 0:
            self._pairs_touching -= 1

    # --- state and forces -----------------------------------------------------
    def _read(self) -> np.ndarray:
        return self._calls.read(self._stride)

    def read_state(self) -> None:
        """Positions and velocities of every UAV in one batch call (parked ones stay put)."""
        vals = self._read()
        n = len(self.bodies)
        self.positions[:] = vals[:n, self._pos_col:self._pos_col + 2]
        self.velocities[:] = vals[:n, self._vel_col:self._vel_col + 2]

    def _clamp(self) -> None:
        """Every velocity over its limit back onto it: one batch read, one batch write."""
        rows = self._velocity_rows
        rows[:] = self._read()[:len(rows), self._vel_col:self._vel_col + 2]
        if clamp_speeds(rows, self.speeds, 2.0):
            self._calls.set_velocities()

    def step(self, forces: np.ndarray, dt: float) -> None:
        """Hold the forces for one control period, in ``substeps`` physics steps."""
        np.copyto(self._forces, forces)
        if self._parked:
            self._forces[self._parked] = 0.0  # the loop ignores parked rows; so does the physics
        h = dt / self.substeps
        batch_cap = self.speed_cap == "batch"
        first = first_capped_substep(self.velocities, self._forces, 1.0 / UAV_MASS_KG, h, self.substeps,
                                     self.speeds, 2.0) if batch_cap else self.substeps
        clamping = False
        start = self._control_steps * dt
        set_forces, physics_step = self._calls.set_forces, self._calls.step
        for s in range(self.substeps):
            self.time = start + s * h  # contacts that begin in this substep carry its start time
            # pymunk clears forces after every step, so they are set again each substep
            set_forces()
            physics_step(h)
            if batch_cap:
                # once clamped, every later substep of the period is clamped too: the replay
                # no longer knows the velocities a contact left behind
                clamping = clamping or s >= first or self._pairs_touching > 0
                if clamping:
                    self.clamped_substeps += 1
                    self._clamp()
            if self.on_substep is not None:
                self.on_substep(self, s)
        self._control_steps += 1
        self.time = self._control_steps * dt
        self.read_state()

    def park(self, i: int) -> None:
        """Take an arrived UAV out of the airspace: its shape leaves the space, so it is no
        longer an obstacle to anyone; its body stays, at rest, so the batch rows keep
        their order (a removed body would reorder them)."""
        if self.active[i]:
            self.active[i] = False
            self.n_active -= 1
            self.velocities[i] = 0.0
            self.space.remove(self.shapes[i])
            self.bodies[i].velocity = (0.0, 0.0)
            self._parked.append(i)
