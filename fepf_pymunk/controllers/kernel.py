"""The FEPF control step compiled (numba): the same arithmetic as the numpy reference
(``fields.find_interactions`` + ``MamdaniFIS`` + ``total_field`` + ``steer_force``), in
the same order, one pass per UAV instead of ~60 numpy calls per step.

Why compiled: at 14 UAVs the numpy step is ~0.4 ms of fixed call overhead, 30x a C++
ORCA step. Why the same order: sums of a UAV's pushes run UAVs, then obstacles, then
merged ellipses, each by index, exactly as the reference's canonical sort, so the two
agree bit for bit wherever they call the same libm (tested with the reference's
``arctan2`` swapped for libm's; numpy's own arctan2 is SIMD code that can differ in the
last bit, see docs/performance.md).

Neighbour search: UAVs through a uniform grid rebuilt each step (a counting sort);
static obstacles through a grid built once per world, each cell listing (in index
order) the obstacles whose enclosing circle comes within ``reach + max radius`` of it.
Both grids only pre-select; the exact clearance test decides, as in the reference.

Call overhead: at 14 UAVs the whole step is a few microseconds, so what numba does around
it counts. The step is compiled without reference counting (``_nrt=False``) and allocates
nothing: the static tables and the scratch are one flat array (``pack_tables``), the
result array comes from the caller. Measured at 14 UAVs, reference counting (atomic
operations for every array handed to a helper) was a quarter of the step replayed hot,
and each array argument or allocation about 0.1-0.2 us with the flight loop's cold caches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from fepf_pymunk.controllers.base import autopilot_at
from fepf_pymunk.controllers.cooperation import (
    CO_SIZE,
    NONE,
    Cooperation,
    cooperative_push_at,
    pair_reach_at,
)
from fepf_pymunk.controllers.ellipse import nearest_at, segment_meets_at
from fepf_pymunk.controllers.fields import (
    ALPHA,
    STILL_MPS,
    course_end_at,
    desired_velocity_at,
    goal_fade_at,
    line_fade_at,
    rotate_at,
)
from fepf_pymunk.fuzzy.engine import PACKED_WIDTH, MamdaniFIS, infer_at
from fepf_pymunk.simulation.step import MAX_ACCEL, RESPONSE_TIME_S
from fepf_pymunk.world.geometry import (
    PREFILTER,
    disc_surface_at,
    hull_surface_at,
    segment_disc_distance_at,
    segment_hull_distance_at,
)
from fepf_pymunk.world.grid import (
    FRAME_SIZE,
    bin_points,
    cell_at,
    disc_frame,
    disc_lists,
    near,
    set_frame,
    set_one_cell,
)
from fepf_pymunk.world.obstacles import ObstacleSet

GRID_MAX_CELLS = 1 << 20   # the obstacle grid's cells grow until there are at most this many
GRID_MIN_CELL_M = 1.0      # [m] smallest grid cell
DENSE_UAVS = 24            # up to this many flying UAVs every pair is checked, without the grid

# rows of the constants vector handed to the kernel
C_REACH, C_THRESHOLD, C_COS, C_SIN, C_RESPONSE, C_MAX_ACCEL, C_STILL = range(7)
C_GRID, C_GRID_RADIUS = 7, 12   # the obstacle grid's frame (world.grid: FRAME_SIZE floats), the largest radius
C_BOUND_ROW, C_GRID_START, C_GRID_ITEMS = range(13, 16)  # where the enclosing circles and grid lists begin
C_GOAL_FADE = 16  # 1.0: fade static obstacles' pushes where the line to the goal keeps clear (fields.goal_fade)
C_SENSING = 17    # [m] other UAVs beyond this centre distance are not seen (Observation.sensing_range)
C_DRAG = 18       # [N s/m] the air's drag the autopilot cancels for its own motion (Observation.drag)
C_FLAGS = 19      # bits: F_TOGO, the goal distances are the scratch's first N floats (Observation.goal_distance);
#                   F_PASSABLE, a UAV whose line to its goal meets a pair's ellipse does not use it (blocking.py)
F_TOGO, F_PASSABLE = 1, 2
# KernelData.per_call: the constants C_SENSING .. C_FLAGS (adjacent) a call sets from its observation
PER_CALL_SENSING, PER_CALL_DRAG, PER_CALL_FLAGS = C_SENSING - C_SENSING, C_DRAG - C_SENSING, C_FLAGS - C_SENSING
CONST_ROW = 8  # the constants are row 8 of the parameter table, after the fuzzy systems
COOP_ROW = 9   # the cooperation (cooperation.Cooperation.packed, CO_*) is row 9, its switch at COOP_ON
COOP_ON = CO_SIZE
PARAM_ROWS = 10


# rows of the parameter table (pack_fuzzy): FIS-1's two input partitions, FIS-2's, the two
# output partitions, the two rule tables (fuzzy.Partition.packed / packed_output,
# MamdaniFIS.packed_rules), then the constants (C_*)
R_INPUTS, R_OUTPUTS, R_RULES = 0, 4, 6
PARAM_COLS = PACKED_WIDTH  # width of the parameter table
# columns of a blocking pair's row (KernelData.build): its obstacles, gap, ellipse
E_FIRST, E_SECOND, E_GAP, E_CX, E_CY, E_SEMI_MAJOR, E_SEMI_MINOR, E_COS, E_SIN = range(9)
ELLIPSE_COLS = 9
D_X, D_Y, D_R = range(3)          # columns of a disc's row: centre [m], radius [m]
X_IS_CIRCLE, X_ROW = range(2)     # an obstacle's two index entries: circle (1) or hull (0), its row there
SYSTEM_1, SYSTEM_2 = 0, 1         # FIS-1 (attraction), FIS-2 (repulsion)


def pack_fuzzy(fis1: MamdaniFIS, fis2: MamdaniFIS) -> np.ndarray:
    """Both fuzzy systems as one (8, 20) table (rows R_*)."""
    table = np.zeros((8, PARAM_COLS))
    for row, p in enumerate((*fis1.inputs, *fis2.inputs)):
        table[R_INPUTS + row] = p.packed
    table[R_OUTPUTS + SYSTEM_1] = fis1.output.packed_output
    table[R_OUTPUTS + SYSTEM_2] = fis2.output.packed_output
    table[R_RULES + SYSTEM_1, :9] = fis1.packed_rules
    table[R_RULES + SYSTEM_2, :9] = fis2.packed_rules
    return table


def obstacle_grid(obstacles: ObstacleSet, reach: float, max_radius: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR lists (start, items) of the obstacles each grid cell can see, and the grid's
    frame (world.grid). A UAV anywhere in a cell is within ``reach`` of an obstacle's
    enclosing circle only if the obstacle is listed there; outside the grid it is within
    reach of none. Cells of at least the reach and a UAV's diameter (GRID_MIN_CELL_M),
    at most GRID_MAX_CELLS of them."""
    grow = reach + max_radius
    frame = disc_frame(obstacles.bound_center, obstacles.bound_radius, grow,
                       max(reach + 2 * max_radius, GRID_MIN_CELL_M), GRID_MAX_CELLS)
    start, items = disc_lists(obstacles.bound_center, obstacles.bound_radius, grow, frame)
    return start, items, frame


# the packed tables' header: where each table begins (and the next ends: H_SCRATCH is where
# the scratch begins), then the shapes numba cannot infer from a flat array
H_PARAMS, H_DISCS, H_HULLS, H_ELLIPSES, H_INDEX, H_SCRATCH, H_N_HULLS, H_HULL_EDGES, H_N_PAIRS = range(9)
HEADER = 9
# the scratch's fields, in order (``scratch_layout``): floats, then integers (viewed as int64)
(S_TOGO, S_CLEAR, S_WORK, S_ELLIPSE, S_NEAR_D, S_ACC, S_FRAME, S_FLOATS,
 S_CELL, S_ITEMS, S_NEAR_J, S_START, S_USER, S_INTS) = range(14)


@njit(cache=True, _nrt=False)
def scratch_layout(n_uavs, n_pairs):
    """Where each scratch field (S_*) of a step of ``n_uavs`` UAVs and ``n_pairs`` blocking
    pairs begins, floats from 0 (S_FLOATS: their count), integers from 0 (S_INTS): a
    routed call's goal distances and route clearances (n each, written by the caller,
    ``KernelData.togo``); headings, goal directions, fields, speeds (4, n, 2); the blocking
    users' clearances and points (pairs, n, 3); neighbour clearances (n); the push sum (2);
    the UAV grid's frame. Integers: cell of each UAV, UAVs by cell, neighbours (n each);
    the cells' starts (at most 4 n + 17); blocking users (pairs, n)."""
    n, n1 = n_uavs, max(n_uavs, 1)
    togo = 0
    clear = togo + n
    work = clear + n
    ell = work + 8 * n
    near_d = ell + 3 * n_pairs * n
    acc = near_d + n1
    frame = acc + 2
    floats = frame + FRAME_SIZE
    cell = 0
    items = cell + n1
    near_j = items + n1
    start = near_j + n1
    user = start + 4 * n + 17
    ints = user + n_pairs * n
    return togo, clear, work, ell, near_d, acc, frame, floats, cell, items, near_j, start, user, ints


@njit(cache=True, _nrt=False)
def scratch_counts(n_uavs, n_pairs):
    """Floats and integers of scratch one step needs (``scratch_layout``)."""
    layout = scratch_layout(n_uavs, n_pairs)
    return layout[S_FLOATS], layout[S_INTS]


def scratch_size(n_uavs: int, n_pairs: int) -> int:
    """Float64 slots of scratch (the integers share them, viewed as int64)."""
    return sum(scratch_counts(n_uavs, n_pairs))


def pack_tables(params: np.ndarray, discs: np.ndarray, hulls: np.ndarray, ell: np.ndarray,
                index: np.ndarray, capacity: int) -> np.ndarray:
    """The five tables as one flat float array behind a header of offsets and shapes, then
    scratch for a step of up to ``capacity`` UAVs. Why one array: each array argument or
    allocation costs a call about 0.1-0.2 us with cold caches, and a whole 14-UAV step is
    about 5 us. The index (small integers) is stored as floats, exactly."""
    tables = (params, discs, hulls, ell, index.astype(float))
    header = np.zeros(HEADER)
    header[[H_PARAMS, H_DISCS, H_HULLS, H_ELLIPSES, H_INDEX, H_SCRATCH]] = \
        HEADER + np.cumsum([0] + [t.size for t in tables])
    header[[H_N_HULLS, H_HULL_EDGES, H_N_PAIRS]] = hulls.shape[1], hulls.shape[2], ell.shape[0]
    return np.concatenate([header] + [t.ravel() for t in tables]
                          + [np.zeros(scratch_size(capacity, ell.shape[0]))])


@dataclass(frozen=True)
class KernelData:
    """Everything about a world and a genome the kernel needs, packed once at build, and
    the kernel's scratch. The scratch is rewritten before it is read on every call, so
    calls stay independent (a routed call's goal distances and route clearances are
    written into its first 2 N floats by ``Fepf.__call__`` just before). Not for threads
    sharing one controller: that write and the call are two steps (the package flies in
    processes, one controller a flight)."""

    obstacles: ObstacleSet
    tables: np.ndarray  # pack_tables: fuzzy systems and constants, discs, hulls, ellipses, index, scratch
    capacity: int       # UAVs the scratch in ``tables`` has room for
    per_call: np.ndarray  # a view of the constants each call sets from its observation: sensing range, drag, flags
    flags: int = 0        # the static bits of C_FLAGS (F_PASSABLE)

    def larger_tables(self, n_uavs: int) -> np.ndarray:
        """A copy of ``tables`` with scratch for ``n_uavs``, for a call with more UAVs than
        ``capacity`` (allocated on every such call: no flight makes one, see ``Fepf.build``)."""
        end = int(self.tables[H_SCRATCH])
        return np.concatenate([self.tables[:end], np.zeros(scratch_size(n_uavs, int(self.tables[H_N_PAIRS])))])

    @classmethod
    def build(cls, obstacles: ObstacleSet, fis1: MamdaniFIS, fis2: MamdaniFIS, reach: float, threshold: float,
              blocking, max_radius: float, capacity: int = 0, alpha: float = ALPHA,
              response_time: float = RESPONSE_TIME_S, max_accel: float = MAX_ACCEL,
              still: float = STILL_MPS, goal_fade: bool = False, passable: bool = False,
              cooperation: Cooperation = NONE) -> "KernelData":
        circle_row, poly_row = obstacles.rows
        kind = np.zeros((len(obstacles), 2), dtype=np.int64)  # obstacle k: X_IS_CIRCLE, X_ROW
        kind[:, X_IS_CIRCLE] = circle_row >= 0
        kind[:, X_ROW] = np.where(circle_row >= 0, circle_row, poly_row)
        circles = np.concatenate([obstacles.circle_center.reshape(-1, 2),
                                  obstacles.circle_radius.reshape(-1, 1)], axis=1)
        bound = np.concatenate([obstacles.bound_center.reshape(-1, 2), obstacles.bound_radius.reshape(-1, 1)], axis=1)
        hull_a, hull_b = (np.ascontiguousarray(h, dtype=float).reshape(len(obstacles.hulls), -1, 2)
                          if len(obstacles.hulls) else np.zeros((0, 1, 2))
                          for h in (obstacles.hulls.a, obstacles.hulls.b))
        ell = np.zeros((len(blocking), ELLIPSE_COLS))  # blocking pair b: columns E_*
        for b, p in enumerate(blocking):
            ell[b, [E_FIRST, E_SECOND, E_GAP, E_CX, E_CY, E_SEMI_MAJOR, E_SEMI_MINOR, E_COS, E_SIN]] = (
                p.first, p.second, p.gap, *p.ellipse.center, p.ellipse.semi_major, p.ellipse.semi_minor,
                np.cos(p.ellipse.angle), np.sin(p.ellipse.angle))
        start, items, frame = obstacle_grid(obstacles, reach, max_radius)
        consts = np.zeros(PARAM_COLS)
        consts[[C_REACH, C_THRESHOLD, C_COS, C_SIN, C_RESPONSE, C_MAX_ACCEL, C_STILL]] = (
            reach, threshold, math.cos(alpha), math.sin(alpha), response_time, max_accel, still)
        consts[C_GRID:C_GRID + FRAME_SIZE] = frame
        consts[C_GRID_RADIUS] = max_radius
        consts[[C_BOUND_ROW, C_GRID_START, C_GRID_ITEMS]] = len(circles), kind.size, kind.size + len(start)
        consts[C_GOAL_FADE] = float(goal_fade)
        consts[C_SENSING] = math.inf
        consts[C_DRAG] = 0.0
        flags = F_PASSABLE if passable else 0
        consts[C_FLAGS] = flags
        coop = np.zeros(PARAM_COLS)
        coop[:CO_SIZE] = cooperation.packed
        coop[COOP_ON] = float(cooperation.on)
        params = np.vstack([pack_fuzzy(fis1, fis2), consts, coop])
        discs = np.concatenate([circles, bound])                 # circles, then every enclosing circle
        hulls = np.stack([hull_a, hull_b])                       # edge starts, edge ends
        index = np.concatenate([kind.ravel(), start, items])
        tables = pack_tables(params, discs, hulls, ell, index, capacity)
        row = int(tables[H_PARAMS]) + CONST_ROW * PARAM_COLS
        return cls(obstacles, tables, capacity, tables[row + C_SENSING:row + C_FLAGS + 1], flags)

    def togo(self, tables: np.ndarray, n: int) -> np.ndarray:
        """Where a routed call's goal distances and route clearances go in ``tables``: the
        scratch's S_TOGO and S_CLEAR fields (adjacent), as (2, n)."""
        layout = scratch_layout(n, int(tables[H_N_PAIRS]))
        at = int(tables[H_SCRATCH])
        return tables[at + layout[S_TOGO]:at + layout[S_CLEAR] + n].reshape(2, n)



# ---------------------------------------------------------------- the compiled step
# Built from named functions, each the one definition every path uses: fuzzy.infer_at
# (memberships, cut levels, centroid), ellipse.nearest_at, geometry.disc_surface_at and
# hull_surface_at, fields.rotate_at, goal_fade_at and desired_velocity_at,
# base.autopilot_at. What is only here is the composition: neighbour search, the
# canonical order of the sums, and the packed tables. builtin min / max differ from
# numpy's in two ways: of equal arguments only in the sign of zero, which no path here
# turns into a different value; and with NaN (numpy propagates it, builtins return
# whichever argument wins the comparison), handled where a force needs it.


@njit(cache=True, _nrt=False)
def _fis(x1, x2, params, system):
    """FIS-1 (SYSTEM_1) or FIS-2 (SYSTEM_2) of the parameter table: fuzzy.infer_at."""
    return infer_at(x1, x2, params[R_INPUTS + 2 * system], params[R_INPUTS + 2 * system + 1],
                    params[R_RULES + system], params[R_OUTPUTS + system])


@njit(cache=True)
def infer_many(x1, x2, params, system):
    """The compiled inference over arrays of input pairs, one pair at a time as a control
    step calls it (for the tests and the fuzzy benchmark)."""
    out = np.empty(x1.shape[0])
    for m in range(x1.shape[0]):
        out[m] = _fis(x1[m], x2[m], params, system)
    return out


@njit(cache=True, _nrt=False)
def _attraction(pos, vel, radii, goals, active, params, still, heading, goal_dir, field, speed, togo, routed):
    """Every UAV's speed, goal direction, heading (its velocity's, or the goal's when
    still: fields.headings) and attractive field m_a (goal direction), m_a = FIS-1(GOALDIST,
    VELDIFF) (Eq. 6), GOALDIST from the route's length to go when ``routed``. Returns the
    number of active UAVs and their largest radius."""
    r_max = 0.0
    n_act = 0
    for i in range(pos.shape[0]):
        sp = math.hypot(vel[i, 0], vel[i, 1])
        speed[i] = sp
        gx, gy = goals[i, 0] - pos[i, 0], goals[i, 1] - pos[i, 1]
        gn = math.hypot(gx, gy)
        gd = gn if gn > 0 else 1.0
        goal_dir[i, 0], goal_dir[i, 1] = gx / gd, gy / gd
        if sp > still:  # so sp > 0: the reference's zero guard never applies here
            heading[i, 0], heading[i, 1] = vel[i, 0] / sp, vel[i, 1] / sp
        else:
            heading[i, 0], heading[i, 1] = goal_dir[i, 0], goal_dir[i, 1]
        m_a = 0.0
        if active[i]:
            m_a = _fis(max((togo[i] if routed else gn) - radii[i], 0.0), sp, params, SYSTEM_1)
            n_act += 1
            r_max = max(r_max, radii[i])
        field[i, 0], field[i, 1] = m_a * goal_dir[i, 0], m_a * goal_dir[i, 1]
    return n_act, r_max


@njit(cache=True, _nrt=False)
def _blocking_users(pos, radii, active, goals, ell, reach, threshold, passable, user, nearest):
    """Symmetric blocking (fields.blocking_users): ``user[b, i]`` = 1 when active UAV i
    cannot pass pair b's gap safely, is outside its ellipse and has it within reach (and,
    when ``passable``, its line to its goal does not meet the ellipse); ``nearest[b, i]``
    then holds its clearance to the ellipse and the nearest point."""
    user[:] = 0
    for b in range(ell.shape[0]):
        for i in range(pos.shape[0]):
            if not active[i] or not ell[b, E_GAP] < 2 * (radii[i] + threshold):
                continue
            off = math.hypot(pos[i, 0] - ell[b, E_CX], pos[i, 1] - ell[b, E_CY])
            if not off - ell[b, E_SEMI_MAJOR] - radii[i] < reach:
                continue
            dist, qx, qy = nearest_at(pos[i, 0], pos[i, 1], ell[b, E_CX], ell[b, E_CY], ell[b, E_SEMI_MAJOR],
                                      ell[b, E_SEMI_MINOR], ell[b, E_COS], ell[b, E_SIN])
            if dist > radii[i] and dist - radii[i] < reach:
                if passable and segment_meets_at(pos[i, 0], pos[i, 1], goals[i, 0], goals[i, 1], ell[b, E_CX],
                                                 ell[b, E_CY], ell[b, E_SEMI_MAJOR], ell[b, E_SEMI_MINOR],
                                                 ell[b, E_COS], ell[b, E_SIN]):
                    continue
                user[b, i] = 1
                nearest[b, i, 0], nearest[b, i, 1], nearest[b, i, 2] = dist - radii[i], qx, qy


@njit(cache=True, _nrt=False)
def _uav_grid(pos, active, n_act, window, frame, cell_of, uitems, ustart):
    """The active UAVs binned (world.grid.bin_points) into a grid of cells at least the
    UAV-UAV reach ``window`` wide, at most 4 n + 16 of them; up to DENSE_UAVS UAVs share
    one cell: every pair."""
    if n_act > DENSE_UAVS:
        xmin = ymin = np.inf
        xmax = ymax = -np.inf
        for i in range(pos.shape[0]):
            if active[i]:
                xmin, xmax = min(xmin, pos[i, 0]), max(xmax, pos[i, 0])
                ymin, ymax = min(ymin, pos[i, 1]), max(ymax, pos[i, 1])
        set_frame(frame, xmin, ymin, xmax, ymax, window, 4 * n_act + 16)
    else:
        set_one_cell(frame)
    bin_points(pos, active, frame, cell_of, ustart, uitems)


@njit(cache=True, _nrt=False)
def _uav_neighbours(i, pos, radii, reach, window, sensing, frame, cell_of, uitems, ustart, near_j, near_d,
                    speed, cooperate, coop):
    """The other UAVs within ``reach`` (surface to surface) and seen (centre distance at most
    ``sensing``) of UAV i, from the 3 x 3 cells around it, sorted by index into near_j /
    near_d (their clearances); returns how many. With ``cooperate`` a pair also has to be
    within the crowd rules' reach of the pair at their present speeds ``speed``
    (cooperation.pair_reach_at, ``coop`` the rules' packed parameters), beyond which it
    pushes exactly nothing: the crowd's neighbours are the few that can push, not all
    within 30 m."""
    xi, yi, ri = pos[i, 0], pos[i, 1], radii[i]
    si = speed[i]
    cnt = 0
    for t in range(near(frame, cell_of[i], ustart, uitems, near_j)):
        j = near_j[t]   # read before the sorted list (never longer than t) can overwrite it
        dx, dy = pos[j, 0] - xi, pos[j, 1] - yi
        if j == i or abs(dx) > window or abs(dy) > window:
            continue
        lim = reach + ri + radii[j]
        if dx * dx + dy * dy > lim * lim * PREFILTER:  # surely out of reach: no hypot
            continue
        centre = math.hypot(dx, dy)
        if centre > sensing:
            continue
        d = centre - ri - radii[j]
        if d < reach and (not cooperate or d < pair_reach_at(si + speed[j], coop)):
            w = cnt  # insertion sort by index: a handful of neighbours
            while w > 0 and near_j[w - 1] > j:
                near_j[w], near_d[w] = near_j[w - 1], near_d[w - 1]
                w -= 1
            near_j[w], near_d[w] = j, d
            cnt += 1
    return cnt


@njit(cache=True, _nrt=False)
def _obstacle_surface(px, py, discs, hulls, index, k):
    """Signed distance from (px, py) to static obstacle k's steering shape and the nearest point."""
    row = int(index[2 * k + X_ROW])  # among the circles or among the polygons
    if index[2 * k + X_IS_CIRCLE] == 1.0:
        return disc_surface_at(px, py, discs[row, D_X], discs[row, D_Y], discs[row, D_R])
    return hull_surface_at(px, py, hulls[0], hulls[1], row)


@njit(cache=True, _nrt=False)
def _line_distance(px, py, qx, qy, discs, hulls, index, k):
    """Distance from the segment p-q to static obstacle k's steering shape."""
    row = int(index[2 * k + X_ROW])
    if index[2 * k + X_IS_CIRCLE] == 1.0:
        return segment_disc_distance_at(px, py, qx, qy, discs[row, D_X], discs[row, D_Y], discs[row, D_R])
    return segment_hull_distance_at(px, py, qx, qy, hulls[0], hulls[1], row)


@njit(cache=True, _nrt=False)
def _route_gap(px, py, gx, gy, vx, vy, discs, hulls, index, k):
    """The line fade's distance (fields.line_fade): the nearer of the line to the goal and
    the UAV's course over COURSE_S to static obstacle k."""
    ex, ey = course_end_at(px, py, vx, vy)
    return min(_line_distance(px, py, gx, gy, discs, hulls, index, k), _line_distance(px, py, ex, ey, discs, hulls,
                                                                                     index, k))


@njit(cache=True, _nrt=False)
def _push(acc, d, tx, ty, xi, yi, ri, hx, hy, si, is_uav, hjx, hjy, sj, cos_a, sin_a, params, fade):
    """One interaction: direction to the obstacle point, Algorithm 1's sign (the faster of
    the two decides), FIS-2's magnitude times ``fade`` (1, or the goal fade); adds m_r R
    (away) to ``acc`` (Eq. 7)."""
    rx, ry = tx - xi, ty - yi
    nrm = math.hypot(rx, ry)
    nd = nrm if nrm > 0 else 1.0
    wx, wy = rx / nd, ry / nd
    if d < -ri:  # inside a hull (a concave notch): out through the nearest side
        wx, wy = -wx, -wy
    # dot products as np.einsum sums them, from +0: a zero heading (a UAV at rest on its goal)
    # then gives atan2(+0, +0) = 0 as in the reference, not atan2(+0, -0) = pi
    gamma_i = math.atan2(hx * wy - hy * wx, (0.0 + hx * wx) + hy * wy)
    decider = gamma_i  # static obstacles have speed 0
    if is_uav and not si >= sj:
        decider = math.atan2(hjx * -wy - hjy * -wx, (0.0 + hjx * -wx) + hjy * -wy)
    sign = 1.0 if decider >= 0 else -1.0
    m_r = max(_fis(max(d, 0.0), abs(gamma_i), params, SYSTEM_2), 0.0) * fade
    ax, ay = rotate_at(-wx, -wy, cos_a, sin_a, sign)
    acc[0] += m_r * ax
    acc[1] += m_r * ay


@njit(cache=True, _nrt=False)
def _static_pushes(acc, i, pos, vel, radii, heading, speed, goals, discs, hulls, index, ell, user, consts, params,
                   route_clear):
    """The pushes of the static obstacles in reach of UAV i, by index (the obstacle grid
    pre-selects, the exact clearance decides); the two of a blocking pair it sees as one
    ellipse are left out (the ellipse pushes instead). Each push fades by the route's line
    fade in a routed flight (fields.line_fade), else by the goal fade of the safe design."""
    xi, yi, ri = pos[i, 0], pos[i, 1], radii[i]
    reach, threshold = consts[C_REACH], consts[C_THRESHOLD]
    routed = (int(consts[C_FLAGS]) & F_TOGO) != 0
    goal_fade = consts[C_GOAL_FADE] == 1.0 and not routed
    goal_dist = math.hypot(goals[i, 0] - xi, goals[i, 1] - yi) if goal_fade else 0.0
    n_obstacles = discs.shape[0] - int(consts[C_BOUND_ROW])
    bound = discs[int(consts[C_BOUND_ROW]):]
    grid_start = index[int(consts[C_GRID_START]):int(consts[C_GRID_ITEMS])]
    grid_items = index[int(consts[C_GRID_ITEMS]):]
    lo_item, hi_item = 0, 0
    c = cell_at(consts[C_GRID:C_GRID + FRAME_SIZE], xi, yi)
    if c >= 0:  # outside the grid none is in reach
        lo_item, hi_item = int(grid_start[c]), int(grid_start[c + 1])
    everything = ri > consts[C_GRID_RADIUS]  # a UAV larger than the grid was built for checks every obstacle
    if everything:
        lo_item, hi_item = 0, n_obstacles
    for u in range(lo_item, hi_item):
        k = u if everything else int(grid_items[u])
        dx, dy = xi - bound[k, D_X], yi - bound[k, D_Y]
        lim = reach + bound[k, D_R] + ri
        if dx * dx + dy * dy > lim * lim * PREFILTER or not math.hypot(dx, dy) - bound[k, D_R] - ri < reach:
            continue
        dropped = False  # one of a blocking pair this UAV sees as its merged ellipse
        for b in range(ell.shape[0]):
            if user[b, i] and (int(ell[b, E_FIRST]) == k or int(ell[b, E_SECOND]) == k):
                dropped = True
                break
        if dropped:
            continue
        surf, tx, ty = _obstacle_surface(xi, yi, discs, hulls, index, k)
        d = surf - ri
        if d < reach:
            fade = 1.0
            if goal_fade:  # the clearance the UAV would have at its goal, as the reference measures it
                g_surf, _, _ = _obstacle_surface(goals[i, 0], goals[i, 1], discs, hulls, index, k)
                fade = goal_fade_at(max(d, 0.0), g_surf - ri, goal_dist, threshold)
            elif routed:   # the gap of the straight line to the route's point
                fade = line_fade_at(_route_gap(xi, yi, goals[i, 0], goals[i, 1], vel[i, 0], vel[i, 1], discs, hulls,
                                               index, k) - ri, route_clear)
            _push(acc, d, tx, ty, xi, yi, ri, heading[i, 0], heading[i, 1], speed[i], False, 0.0, 0.0, 0.0,
                  consts[C_COS], consts[C_SIN], params, fade)


@njit(cache=True, _nrt=False)
def fepf_forces(pos, vel, radii, speeds, masses, goals, active, tables, out):
    """One FEPF step: the forces (N, 2) [N] into ``out``; see the module docstring.

    Compiled without numba's reference counting and allocates nothing: scratch comes from
    the end of ``tables`` (``KernelData.larger_tables``). Nothing is bounds-checked inside,
    so the shapes are checked here."""
    n = pos.shape[0]
    if not (out.shape[0] == n and out.shape[1] == 2 and pos.shape[1] == 2 and vel.shape[0] == n
            and vel.shape[1] == 2 and goals.shape[0] == n and goals.shape[1] == 2 and radii.shape[0] == n
            and speeds.shape[0] == n and masses.shape[0] == n and active.shape[0] == n):
        raise ValueError("fepf_forces: every UAV array needs one row per UAV and out the shape (N, 2)")
    n_hulls, n_edges, n_pairs = int(tables[H_N_HULLS]), int(tables[H_HULL_EDGES]), int(tables[H_N_PAIRS])
    at_discs, at_hulls, at_ell = int(tables[H_DISCS]), int(tables[H_HULLS]), int(tables[H_ELLIPSES])
    at_index, at_scratch = int(tables[H_INDEX]), int(tables[H_SCRATCH])
    params = tables[int(tables[H_PARAMS]):at_discs].reshape((PARAM_ROWS, PARAM_COLS))
    discs = tables[at_discs:at_hulls].reshape(((at_hulls - at_discs) // 3, 3))
    hulls = tables[at_hulls:at_ell].reshape((2, n_hulls, n_edges, 2))
    ell = tables[at_ell:at_index].reshape((n_pairs, ELLIPSE_COLS))
    index = tables[at_index:at_scratch]
    lay = scratch_layout(n, n_pairs)
    n_float, n_int = lay[S_FLOATS], lay[S_INTS]
    if tables.shape[0] - at_scratch < n_float + n_int:
        raise ValueError("the kernel's scratch is too small for this many UAVs (KernelData.larger_tables)")
    fwork = tables[at_scratch:at_scratch + n_float]
    iwork = tables[at_scratch + n_float:at_scratch + n_float + n_int].view(np.int64)
    togo, clear = fwork[lay[S_TOGO]:lay[S_TOGO] + n], fwork[lay[S_CLEAR]:lay[S_CLEAR] + n]
    work = fwork[lay[S_WORK]:lay[S_ELLIPSE]].reshape((4, n, 2))
    heading, goal_dir, field, speed = work[0], work[1], work[2], work[3, :, 0]
    e_work = fwork[lay[S_ELLIPSE]:lay[S_NEAR_D]].reshape((n_pairs, n, 3))
    near_d = fwork[lay[S_NEAR_D]:lay[S_ACC]]
    acc = fwork[lay[S_ACC]:lay[S_FRAME]]
    frame = fwork[lay[S_FRAME]:lay[S_FLOATS]]
    cell_of, uitems, near_j = iwork[lay[S_CELL]:lay[S_ITEMS]], iwork[lay[S_ITEMS]:lay[S_NEAR_J]], \
        iwork[lay[S_NEAR_J]:lay[S_START]]
    user = iwork[lay[S_USER]:lay[S_INTS]].reshape((n_pairs, n))
    consts = params[CONST_ROW]
    reach = consts[C_REACH]

    flags = int(consts[C_FLAGS])
    routed = (flags & F_TOGO) != 0
    n_act, r_max = _attraction(pos, vel, radii, goals, active, params, consts[C_STILL], heading, goal_dir, field, speed,
                               togo, (flags & F_TOGO) != 0)
    _blocking_users(pos, radii, active, goals, ell, reach, consts[C_THRESHOLD], (flags & F_PASSABLE) != 0, user,
                    e_work)
    coop = params[COOP_ROW]
    cooperate = coop[COOP_ON] == 1.0
    uav_reach = reach
    if cooperate:   # only the crowd rules push between UAVs: their reach at the fastest present speed
        smax = 0.0
        for k in range(n):
            if active[k]:
                smax = max(smax, speed[k])
        uav_reach = pair_reach_at(2.0 * smax, coop)
    window = uav_reach + 2 * r_max
    window = window + 1e-9 * (1.0 + window)  # the grid only pre-selects; d < uav_reach decides
    ustart = iwork[lay[S_START]:lay[S_USER]]
    _uav_grid(pos, active, n_act, window, frame, cell_of, uitems, ustart)
    cos_a, sin_a = consts[C_COS], consts[C_SIN]
    for i in range(n):
        if not active[i]:
            continue
        xi, yi, ri, hx, hy, si = pos[i, 0], pos[i, 1], radii[i], heading[i, 0], heading[i, 1], speed[i]
        acc[0] = 0.0
        acc[1] = 0.0
        # pushes in the reference's canonical order: UAVs, static obstacles, merged ellipses, each by index
        for u in range(_uav_neighbours(i, pos, radii, uav_reach, window, consts[C_SENSING], frame, cell_of, uitems,
                                       ustart, near_j, near_d, speed, cooperate, coop)):
            j = near_j[u]
            if cooperate:   # the crowd rules (cooperation.py), in the same place of the sum
                fx, fy = cooperative_push_at(pos[j, 0] - xi, pos[j, 1] - yi, vel[i, 0], vel[i, 1], vel[j, 0], vel[j, 1],
                                             ri + radii[j], near_d[u], coop)
                acc[0] += fx
                acc[1] += fy
            else:
                _push(acc, near_d[u], pos[j, 0], pos[j, 1], xi, yi, ri, hx, hy, si, True, heading[j, 0],
                      heading[j, 1], speed[j], cos_a, sin_a, params, 1.0)
        _static_pushes(acc, i, pos, vel, radii, heading, speed, goals, discs, hulls, index, ell, user, consts, params,
                       clear[i])
        for b in range(n_pairs):
            if user[b, i]:
                fade = 1.0
                if routed:   # as the more pushing of its two obstacles (fields.line_fade)
                    gx, gy, ux, uy = goals[i, 0], goals[i, 1], vel[i, 0], vel[i, 1]
                    fade = max(line_fade_at(_route_gap(xi, yi, gx, gy, ux, uy, discs, hulls, index,
                                                       int(ell[b, E_FIRST])) - ri, clear[i]),
                               line_fade_at(_route_gap(xi, yi, gx, gy, ux, uy, discs, hulls, index,
                                                       int(ell[b, E_SECOND])) - ri, clear[i]))
                _push(acc, e_work[b, i, 0], e_work[b, i, 1], e_work[b, i, 2], xi, yi, ri, hx, hy, si, False,
                      0.0, 0.0, 0.0, cos_a, sin_a, params, fade)
        field[i, 0] += acc[0]
        field[i, 1] += acc[1]
    for i in range(n):  # field -> desired velocity -> autopilot force (fields.field_to_force)
        vx, vy = desired_velocity_at(field[i, 0], field[i, 1], speeds[i])
        out[i, 0], out[i, 1] = autopilot_at(vx, vy, vel[i, 0], vel[i, 1], masses[i], consts[C_RESPONSE],
                                            consts[C_MAX_ACCEL], consts[C_DRAG])
