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

from fepf_pymunk.controllers.base import MAX_ACCEL, RESPONSE_TIME_S
from fepf_pymunk.controllers.fields import ALPHA, STILL_MPS
from fepf_pymunk.fuzzy import MamdaniFIS, Partition
from fepf_pymunk.obstacles import ObstacleSet

GRID_MAX_CELLS = 1 << 20   # the obstacle grid's cells grow until there are at most this many
GRID_MIN_CELL_M = 1.0      # [m] smallest grid cell
PREFILTER = 1.0 + 1e-9     # squared-distance rejections keep this margin; the exact test decides
TINY_SQ = 1e-300            # [m^2] absolute slack of that margin, for squares too small to carry a relative one
BELOW = 1.0 - 1e-9         # squared-norm acceptances keep this margin; near the limit the exact test decides
DENSE_UAVS = 24            # up to this many flying UAVs every pair is checked, without the grid

# rows of the constants vector handed to the kernel
C_REACH, C_THRESHOLD, C_COS, C_SIN, C_RESPONSE, C_MAX_ACCEL, C_STILL = range(7)
C_GRID_X0, C_GRID_Y0, C_GRID_CELL, C_GRID_NX, C_GRID_NY, C_GRID_RADIUS = range(7, 13)
C_BOUND_ROW, C_GRID_START, C_GRID_ITEMS = range(13, 16)  # where the enclosing circles and grid lists begin
C_GOAL_FADE = 16  # 1.0: fade static obstacles' pushes where the line to the goal keeps clear (fields.goal_fade)
N_CONSTS = 17
CONST_ROW = 8  # the constants are row 8 of the parameter table, after the fuzzy systems


def pack_partition(p: Partition) -> np.ndarray:
    """lo, hi, a, b, rise1, rise2, low_top, rise0: what ``Partition.memberships`` uses."""
    rise1, rise2, rise0 = p._slopes
    return np.array([p.lo, p.hi, p.a, p.b, rise1, rise2, p.low_top, rise0])


def pack_output(p: Partition) -> np.ndarray:
    """x0[3], x3[3], rise[3], fall[3], width[3], span[2], middle[2], fallback: what ``centroid`` uses."""
    x0, x3, rise, fall, width, span, middle = p._clip
    return np.concatenate([x0, x3, rise, fall, width, span, middle, [0.5 * (p.lo + p.hi)]])


PARAM_COLS = 20  # width of the parameter table


def pack_fuzzy(fis1: MamdaniFIS, fis2: MamdaniFIS) -> np.ndarray:
    """Both fuzzy systems as one (8, 20) table: rows 0-3 the input partitions (GOALDIST,
    VELDIFF, OBSDIST, ANGDIFF), rows 4-5 the output partitions, rows 6-7 the rule tables
    (output term of rule 3 i + j, as a float)."""
    table = np.zeros((8, PARAM_COLS))
    for row, p in enumerate((*fis1.inputs, *fis2.inputs)):
        table[row, :8] = pack_partition(p)
    table[4] = pack_output(fis1.output)
    table[5] = pack_output(fis2.output)
    table[6, :9] = fis1.rules.ravel()
    table[7, :9] = fis2.rules.ravel()
    return table


def obstacle_grid(obstacles: ObstacleSet, reach: float, max_radius: float
                  ) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float, int, int]]:
    """CSR lists (start, items) of the obstacles each grid cell can see, and the grid's
    origin, cell size [m] and shape. A UAV anywhere in a cell is within ``reach`` of an
    obstacle's enclosing circle only if the obstacle is listed there; outside the grid
    it is within reach of none."""
    k = len(obstacles)
    if k == 0:
        return np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64), (0.0, 0.0, 1.0, 1, 1)
    centre, radius = obstacles.bound_center, obstacles.bound_radius
    margin = 1e-6 * (1.0 + reach)          # [m] rounding guard: the cells only pre-select
    span = radius + reach + max_radius + margin
    lo, hi = (centre - span[:, None]).min(axis=0), (centre + span[:, None]).max(axis=0)
    cell = max(reach + 2 * max_radius, GRID_MIN_CELL_M)
    while math.ceil((hi[0] - lo[0]) / cell) * math.ceil((hi[1] - lo[1]) / cell) > GRID_MAX_CELLS:
        cell *= 2
    nx, ny = max(1, math.ceil((hi[0] - lo[0]) / cell)), max(1, math.ceil((hi[1] - lo[1]) / cell))
    members: list[list[int]] = [[] for _ in range(nx * ny)]
    for o in range(k):  # once per world
        x0, x1 = (centre[o, 0] - span[o] - lo[0]) / cell, (centre[o, 0] + span[o] - lo[0]) / cell
        y0, y1 = (centre[o, 1] - span[o] - lo[1]) / cell, (centre[o, 1] + span[o] - lo[1]) / cell
        for cx in range(max(0, int(x0)), min(nx - 1, int(x1)) + 1):
            for cy in range(max(0, int(y0)), min(ny - 1, int(y1)) + 1):
                # keep the cell if its nearest point is within span of the centre
                px = min(max(centre[o, 0], lo[0] + cx * cell), lo[0] + (cx + 1) * cell)
                py = min(max(centre[o, 1], lo[1] + cy * cell), lo[1] + (cy + 1) * cell)
                if math.hypot(px - centre[o, 0], py - centre[o, 1]) <= span[o]:
                    members[cy * nx + cx].append(o)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(m) for m in members])
    items = np.array([o for m in members for o in m], dtype=np.int64)
    return start, items, (float(lo[0]), float(lo[1]), float(cell), nx, ny)


# the packed tables' header: where each table begins (and the next ends), then the shapes
# numba cannot infer from a flat array; the scratch area follows the last table
H_PARAMS, H_DISCS, H_HULLS, H_ELL, H_INDEX, H_SCRATCH, H_N_HULLS, H_HULL_EDGES, H_N_PAIRS = range(9)
HEADER = 9


@njit(cache=True, _nrt=False)
def scratch_counts(n_uavs, n_pairs):
    """Floats and integers of scratch one step needs for ``n_uavs`` UAVs and ``n_pairs``
    blocking pairs (their layout: ``fepf_forces``)."""
    n1 = max(n_uavs, 1)
    return 8 * n_uavs + 3 * n_pairs * n_uavs + n1 + 2, 3 * n1 + 4 * n_uavs + 17 + n_pairs * n_uavs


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
    header[H_PARAMS:H_SCRATCH + 1] = HEADER + np.cumsum([0] + [t.size for t in tables])
    header[[H_N_HULLS, H_HULL_EDGES, H_N_PAIRS]] = hulls.shape[1], hulls.shape[2], ell.shape[0]
    return np.concatenate([header] + [t.ravel() for t in tables]
                          + [np.zeros(scratch_size(capacity, ell.shape[0]))])


@dataclass(frozen=True)
class KernelData:
    """Everything about a world and a genome the kernel needs, packed once at build, and
    the kernel's scratch. The scratch is rewritten before it is read on every call, so
    calls stay independent. Threads may share it: the kernel is compiled without
    ``nogil``, so calls are serialised by the GIL (a ``nogil`` or ``parallel`` kernel would
    need scratch of its own per call)."""

    obstacles: ObstacleSet
    tables: np.ndarray  # pack_tables: fuzzy systems and constants, discs, hulls, ellipses, index, scratch
    capacity: int       # UAVs the scratch in ``tables`` has room for

    def larger_tables(self, n_uavs: int) -> np.ndarray:
        """A copy of ``tables`` with scratch for ``n_uavs``, for a call with more UAVs than
        ``capacity`` (allocated on every such call: no flight makes one, see ``Fepf.build``)."""
        end = int(self.tables[H_SCRATCH])
        return np.concatenate([self.tables[:end], np.zeros(scratch_size(n_uavs, int(self.tables[H_N_PAIRS])))])

    @classmethod
    def build(cls, obstacles: ObstacleSet, fis1: MamdaniFIS, fis2: MamdaniFIS, reach: float, threshold: float,
              blocking, max_radius: float, capacity: int = 0, alpha: float = ALPHA,
              response_time: float = RESPONSE_TIME_S, max_accel: float = MAX_ACCEL,
              still: float = STILL_MPS, goal_fade: bool = False) -> "KernelData":
        circle_row, poly_row = obstacles._rows
        # obstacle k: (is circle, row among circles or polygons)
        kind = np.stack([circle_row >= 0, np.where(circle_row >= 0, circle_row, poly_row)], axis=1).astype(np.int64)
        circles = np.concatenate([obstacles.circle_center.reshape(-1, 2),
                                  obstacles.circle_radius.reshape(-1, 1)], axis=1)
        bound = np.concatenate([obstacles.bound_center.reshape(-1, 2), obstacles.bound_radius.reshape(-1, 1)], axis=1)
        hull_a, hull_b = (np.ascontiguousarray(h, dtype=float).reshape(len(obstacles.hulls), -1, 2)
                          if len(obstacles.hulls) else np.zeros((0, 1, 2)) for h in (obstacles.hulls.a, obstacles.hulls.b))
        # blocking pair b: first, second, gap, centre x, y, semi-axes a, b, cos, sin of its angle
        ell = np.array([[p.first, p.second, p.gap, *p.ellipse.center, p.ellipse.semi_major, p.ellipse.semi_minor,
                         np.cos(p.ellipse.angle), np.sin(p.ellipse.angle)] for p in blocking],
                       dtype=float).reshape(-1, 9)
        start, items, (gx, gy, cell, nx, ny) = obstacle_grid(obstacles, reach, max_radius)
        consts = np.zeros(PARAM_COLS)
        consts[[C_REACH, C_THRESHOLD, C_COS, C_SIN, C_RESPONSE, C_MAX_ACCEL, C_STILL]] = (
            reach, threshold, math.cos(alpha), math.sin(alpha), response_time, max_accel, still)
        consts[[C_GRID_X0, C_GRID_Y0, C_GRID_CELL, C_GRID_NX, C_GRID_NY, C_GRID_RADIUS]] = gx, gy, cell, nx, ny, max_radius
        consts[[C_BOUND_ROW, C_GRID_START, C_GRID_ITEMS]] = len(circles), kind.size, kind.size + len(start)
        consts[C_GOAL_FADE] = float(goal_fade)
        params = np.vstack([pack_fuzzy(fis1, fis2), consts])
        discs = np.concatenate([circles, bound])                 # circles, then every enclosing circle
        hulls = np.stack([hull_a, hull_b])                       # edge starts, edge ends
        index = np.concatenate([kind.ravel(), start, items])
        return cls(obstacles, pack_tables(params, discs, hulls, ell, index, capacity), capacity)



# ---------------------------------------------------------------- the compiled part
# builtin min / max differ from numpy's in two ways: of equal arguments only in the sign of
# zero, which no path here turns into a different value; and with NaN (numpy propagates it,
# builtins return whichever argument wins the comparison), handled where a force needs it


@njit(cache=True, _nrt=False)
def _memberships(x, p, row):
    """Partition.memberships for one value: the three memberships of partition ``p[row]``."""
    lo, a, b = p[row, 0], p[row, 2], p[row, 3]
    x = min(max(x, lo), p[row, 1])
    up1 = (x - a) * p[row, 4]
    up2 = (x - b) * p[row, 5]
    low = 1.0 - up1
    if p[row, 6] > lo:
        low = min(low, (x - lo) * p[row, 7])
    return (min(max(low, 0.0), 1.0), min(max(min(up1, 1.0 - up2), 0.0), 1.0), min(max(up2, 0.0), 1.0))


@njit(cache=True, _nrt=False)
def _infer(x1, x2, params, system):
    """MamdaniFIS.__call__ for one input pair of system 0 (FIS-1) or 1 (FIS-2): fire (min),
    cut levels (max), exact centroid."""
    a0, a1, a2 = _memberships(x1, params, 2 * system)
    b0, b1, b2 = _memberships(x2, params, 2 * system + 1)
    # cut levels: the strongest rule of each output term (np.max of strength x one-hot; the
    # strengths are >= 0, so a term no rule fires stays at 0)
    l0 = l1 = l2 = 0.0
    for r in range(9):
        a = a0 if r < 3 else (a1 if r < 6 else a2)
        b = b0 if r % 3 == 0 else (b1 if r % 3 == 1 else b2)
        strength = min(a, b)
        term = params[6 + system, r]
        if term == 0.0:
            l0 = max(l0, strength)
        elif term == 1.0:
            l1 = max(l1, strength)
        else:
            l2 = max(l2, strength)
    o = 4 + system  # the output partition's row
    area = 0.0
    moment = 0.0
    for k in range(3):
        x0, x3 = params[o, k], params[o, 3 + k]
        rise, fall, width = params[o, 6 + k], params[o, 9 + k], params[o, 12 + k]
        level = l0 if k == 0 else (l1 if k == 1 else l2)
        xa = x0 + level * rise
        xb = x3 - level * fall
        t_area = 0.5 * level * (width + (xb - xa))
        t_moment = level * ((xa - x0) * (x0 + 2 * xa) * (1 / 6) + (xb - xa) * (xa + xb) * 0.5
                            + (x3 - xb) * (2 * xb + x3) * (1 / 6))
        if k == 0:
            area, moment = t_area, t_moment
        else:
            area += t_area
            moment += t_moment
    h0 = min(min(l0, l1), 0.5)
    h1 = min(min(l1, l2), 0.5)
    ov0 = h0 * params[o, 15] * (1.0 - h0)
    ov1 = h1 * params[o, 16] * (1.0 - h1)
    area = area - (ov0 + ov1)
    moment = moment - (ov0 * params[o, 17] + ov1 * params[o, 18])
    if area > 1e-300:
        return moment / area
    return params[o, 19]


@njit(cache=True)
def infer_many(x1, x2, params, system):
    """The compiled inference over arrays of input pairs, one pair at a time as a control
    step calls it (for the tests and the fuzzy benchmark)."""
    out = np.empty(x1.shape[0])
    for m in range(x1.shape[0]):
        out[m] = _infer(x1[m], x2[m], params, system)
    return out


@njit(cache=True, _nrt=False)
def _ellipse_nearest(px0, py0, ell, row):
    """Ellipse.nearest for one point and ellipse ``ell[row]``: signed distance and the nearest
    point (world frame)."""
    cx, cy, a, b, c, s = ell[row, 3], ell[row, 4], ell[row, 5], ell[row, 6], ell[row, 7], ell[row, 8]
    dx, dy = px0 - cx, py0 - cy
    q0 = c * dx + s * dy
    q1 = -s * dx + c * dy
    px, py = abs(q0), abs(q1)
    tx = math.sqrt(0.5)
    ty = math.sqrt(0.5)
    for _ in range(4):
        x, y = a * tx, b * ty
        ex = (a * a - b * b) * (tx * tx * tx) / a
        ey = (b * b - a * a) * (ty * ty * ty) / b
        rx, ry = x - ex, y - ey
        qx, qy = px - ex, py - ey
        r = math.hypot(rx, ry)
        qn = max(math.hypot(qx, qy), 1e-300)
        tx = min(max((qx * r / qn + ex) / a, 0.0), 1.0)
        ty = min(max((qy * r / qn + ey) / b, 0.0), 1.0)
        t = max(math.hypot(tx, ty), 1e-300)
        tx, ty = tx / t, ty / t
    n0 = math.copysign(a * tx, q0)
    n1 = math.copysign(b * ty, q1)
    dist = math.hypot(q0 - n0, q1 - n1)
    if math.hypot(q0 / a, q1 / b) < 1.0:
        dist = -dist
    return dist, c * n0 - s * n1 + cx, s * n0 + c * n1 + cy


@njit(cache=True, _nrt=False)
def _hull_surface(px, py, hulls, row):
    """PolygonBatch.surface for one point and padded polygon ``row``: signed distance, nearest point."""
    best = np.inf
    best_sq = np.inf  # edges surely farther than the best so far skip the hypot
    nx = ny = 0.0
    crossings = 0
    for e in range(hulls.shape[2]):
        ax, ay, bx, by = hulls[0, row, e, 0], hulls[0, row, e, 1], hulls[1, row, e, 0], hulls[1, row, e, 1]
        abx, aby = bx - ax, by - ay
        apx, apy = px - ax, py - ay
        denom = abx * abx + aby * aby
        t = (apx * abx + apy * aby) / (denom if denom > 0 else 1.0)
        t = min(max(t, 0.0), 1.0)
        qx, qy = ax + t * abx, ay + t * aby
        ex, ey = px - qx, py - qy
        if ex * ex + ey * ey <= best_sq:
            d = math.hypot(ex, ey)
            if d < best:  # np.argmin: the first smallest
                best, nx, ny = d, qx, qy
                best_sq = d * d * PREFILTER + TINY_SQ
        if (ay > py) != (by > py):
            if px < ax + (py - ay) * (bx - ax) / (by - ay):
                crossings += 1
    if crossings % 2 == 1:
        best = -best
    return best, nx, ny


@njit(cache=True, _nrt=False)
def _goal_fade(d, d_goal, goal_dist, threshold):
    """fields.goal_fade for one static interaction: clip(1 - c / tau) with c, the bound of
    the clearance along the straight line to the goal, (max(d, 0) + d_goal - rho) / 2."""
    c = (max(d, 0.0) + d_goal - goal_dist) * 0.5
    return min(max(1.0 - c / threshold, 0.0), 1.0)


@njit(cache=True, _nrt=False)
def _push(acc, d, tx, ty, xi, yi, ri, hx, hy, si, is_uav, hjx, hjy, sj, cos_a, sin_a, params, fade):
    """One interaction row: direction to the obstacle point, Algorithm 1's sign, FIS-2's
    magnitude times ``fade`` (1, or the goal fade); adds m_r R (away) to ``acc``."""
    rx, ry = tx - xi, ty - yi
    nrm = math.hypot(rx, ry)
    nd = nrm if nrm > 0 else 1.0
    wx, wy = rx / nd, ry / nd
    if d < -ri:  # inside a hull (a concave notch): out through the nearest side
        wx, wy = -wx, -wy
    # dot products as np.einsum sums them, from +0: a zero heading (a UAV at rest on its goal)
    # then gives atan2(+0, +0) = 0 as in the reference, not atan2(+0, -0) = pi
    gamma_i = math.atan2(hx * wy - hy * wx, (0.0 + hx * wx) + hy * wy)
    decider = gamma_i  # the faster decides; static obstacles have speed 0
    if is_uav and not si >= sj:
        decider = math.atan2(hjx * -wy - hjy * -wx, (0.0 + hjx * -wx) + hjy * -wy)
    sign = 1.0 if decider >= 0 else -1.0
    m_r = max(_infer(max(d, 0.0), abs(gamma_i), params, 1), 0.0) * fade
    ax, ay = -wx, -wy
    s = sin_a * sign  # Algorithm 1's rotation of the away direction
    ax, ay = cos_a * ax - s * ay, s * ax + cos_a * ay
    acc[0] += m_r * ax
    acc[1] += m_r * ay


@njit(cache=True, _nrt=False)
def fepf_forces(pos, vel, radii, speeds, masses, goals, active, tables, out):
    """One FEPF step: the forces (N, 2) [N] into ``out``; see the module docstring.

    Compiled without numba's reference counting and allocates nothing: with it, every
    array handed to a helper in the inner loops cost two atomic operations (a quarter of a
    14-UAV step replayed hot), and each array argument a heap-allocated wrapper. Scratch
    comes from the end of ``tables`` (``KernelData.larger_tables``). Nothing is bounds-checked
    inside, so the shapes are checked here."""
    n = pos.shape[0]
    if not (out.shape[0] == n and out.shape[1] == 2 and pos.shape[1] == 2 and vel.shape[0] == n
            and vel.shape[1] == 2 and goals.shape[0] == n and goals.shape[1] == 2 and radii.shape[0] == n
            and speeds.shape[0] == n and masses.shape[0] == n and active.shape[0] == n):
        raise ValueError("fepf_forces: every UAV array needs one row per UAV and out the shape (N, 2)")
    start = tables[H_PARAMS:H_SCRATCH + 1]
    n_hulls, n_edges, n_pairs = int(tables[H_N_HULLS]), int(tables[H_HULL_EDGES]), int(tables[H_N_PAIRS])
    params = tables[int(start[0]):int(start[1])].reshape((CONST_ROW + 1, PARAM_COLS))
    discs = tables[int(start[1]):int(start[2])].reshape(((int(start[2]) - int(start[1])) // 3, 3))
    hulls = tables[int(start[2]):int(start[3])].reshape((2, n_hulls, n_edges, 2))
    ell = tables[int(start[3]):int(start[4])].reshape((n_pairs, 9))
    index = tables[int(start[4]):int(start[5])]
    # scratch. floats: headings, goal directions, fields, speeds (4, n, 2); blocking (pairs, n, 3);
    # neighbour clearances (n); the push sum (2). ints: cell of each UAV, UAVs by cell,
    # neighbours (3, n); the cells' starts (at most 4 n + 17); blocking users (pairs, n)
    n1 = max(n, 1)
    n_float, n_int = scratch_counts(n, n_pairs)
    if tables.shape[0] - int(start[5]) < n_float + n_int:
        raise ValueError("the kernel's scratch is too small for this many UAVs (KernelData.larger_tables)")
    fwork = tables[int(start[5]):int(start[5]) + n_float]
    iwork = tables[int(start[5]) + n_float:int(start[5]) + n_float + n_int].view(np.int64)
    consts = params[CONST_ROW]
    n_obstacles = discs.shape[0] - int(consts[C_BOUND_ROW])
    bound = discs[int(consts[C_BOUND_ROW]):]
    grid_start = index[int(consts[C_GRID_START]):int(consts[C_GRID_ITEMS])]
    grid_items = index[int(consts[C_GRID_ITEMS]):]
    reach, threshold = consts[C_REACH], consts[C_THRESHOLD]
    cos_a, sin_a = consts[C_COS], consts[C_SIN]
    response, max_accel, still = consts[C_RESPONSE], consts[C_MAX_ACCEL], consts[C_STILL]
    goal_fade = consts[C_GOAL_FADE] == 1.0

    # headings and speeds (fields.headings), attractive magnitudes (FIS-1)
    work = fwork[:8 * n].reshape((4, n, 2))
    heading, goal_dir, field = work[0], work[1], work[2]
    speed = work[3, :, 0]
    e_work = fwork[8 * n:8 * n + 3 * n_pairs * n].reshape((n_pairs, n, 3))  # clearance, nearest x, y
    near_d = fwork[8 * n + 3 * n_pairs * n:8 * n + 3 * n_pairs * n + n1]
    acc = fwork[8 * n + 3 * n_pairs * n + n1:]
    user = iwork[3 * n1 + 4 * n + 17:].reshape((n_pairs, n))
    user[:] = 0
    r_max = 0.0
    n_act = 0
    for i in range(n):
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
            m_a = _infer(max(gn - radii[i], 0.0), sp, params, 0)
            n_act += 1
            r_max = max(r_max, radii[i])
        field[i, 0], field[i, 1] = m_a * goal_dir[i, 0], m_a * goal_dir[i, 1]

    # symmetric blocking: which active UAVs see each pair as one ellipse (fields.blocking_users)
    for b in range(n_pairs):
        for i in range(n):
            if not active[i] or not ell[b, 2] < 2 * (radii[i] + threshold):
                continue
            off = math.hypot(pos[i, 0] - ell[b, 3], pos[i, 1] - ell[b, 4])
            if not off - ell[b, 5] - radii[i] < reach:
                continue
            dist, qx, qy = _ellipse_nearest(pos[i, 0], pos[i, 1], ell, b)
            if dist > radii[i] and dist - radii[i] < reach:
                user[b, i] = 1
                e_work[b, i, 0], e_work[b, i, 1], e_work[b, i, 2] = dist - radii[i], qx, qy

    # UAVs into a uniform grid of cells at least the UAV-UAV reach wide (counting sort, in
    # index order, so each cell lists its UAVs ascending); a few UAVs skip it and check all
    window = reach + 2 * r_max
    window = window + 1e-9 * (1.0 + window)  # the grid only pre-selects; d < reach decides
    dense = n_act <= DENSE_UAVS
    xmin = ymin = 0.0
    ucell = np.inf  # one cell holding everyone, unless the grid below is built
    unx, uny = 1, 1
    if not dense:
        xmin = ymin = np.inf
        xmax = ymax = -np.inf
        for i in range(n):
            if active[i]:
                xmin, xmax = min(xmin, pos[i, 0]), max(xmax, pos[i, 0])
                ymin, ymax = min(ymin, pos[i, 1]), max(ymax, pos[i, 1])
        if xmax - xmin < 1e12 and ymax - ymin < 1e12:  # else (absurd positions) one cell
            ucell = max(window, 1e-6)
            while (math.floor((xmax - xmin) / ucell) + 1) * (math.floor((ymax - ymin) / ucell) + 1) > 4 * n_act + 16:
                ucell *= 2
            unx, uny = int((xmax - xmin) / ucell) + 1, int((ymax - ymin) / ucell) + 1
    cell_of, uitems, near_j = iwork[:n1], iwork[n1:2 * n1], iwork[2 * n1:3 * n1]
    ustart = iwork[3 * n1:3 * n1 + unx * uny + 1]
    ustart[:] = 0
    for i in range(n):
        if active[i]:
            cx_, cy_ = (pos[i, 0] - xmin) / ucell, (pos[i, 1] - ymin) / ucell
            if not (0.0 <= cx_ < 1e18 and 0.0 <= cy_ < 1e18):  # NaN or absurd: int() would be undefined
                cx_ = cy_ = 0.0
            cell_of[i] = min(int(cy_), uny - 1) * unx + min(int(cx_), unx - 1)
            ustart[cell_of[i] + 1] += 1
    for c in range(unx * uny):
        ustart[c + 1] += ustart[c]
    for i in range(n):  # ustart[c] runs up to the next cell's start, then is restored
        if active[i]:
            uitems[ustart[cell_of[i]]] = i
            ustart[cell_of[i]] += 1
    for c in range(unx * uny - 1, 0, -1):
        ustart[c] = ustart[c - 1]
    ustart[0] = 0
    gx0, gy0, cell = consts[C_GRID_X0], consts[C_GRID_Y0], consts[C_GRID_CELL]
    gnx, gny = int(consts[C_GRID_NX]), int(consts[C_GRID_NY])
    grid_radius = consts[C_GRID_RADIUS]

    for i in range(n):
        if not active[i]:
            continue
        xi, yi, ri = pos[i, 0], pos[i, 1], radii[i]
        hx, hy, si = heading[i, 0], heading[i, 1], speed[i]
        goal_dist = math.hypot(goals[i, 0] - xi, goals[i, 1] - yi) if goal_fade else 0.0
        acc[0] = 0.0
        acc[1] = 0.0
        # --- other UAVs in reach: from the 3 x 3 cells around, then in index order
        cnt = 0
        cx, cy = cell_of[i] % unx, cell_of[i] // unx
        for ny_ in range(max(cy - 1, 0), min(cy + 2, uny)):
            for nx_ in range(max(cx - 1, 0), min(cx + 2, unx)):
                c = ny_ * unx + nx_
                for u in range(ustart[c], ustart[c + 1]):
                    j = uitems[u]
                    dx, dy = pos[j, 0] - xi, pos[j, 1] - yi
                    if j == i or abs(dx) > window or abs(dy) > window:
                        continue
                    lim = reach + ri + radii[j]
                    if dx * dx + dy * dy > lim * lim * PREFILTER:  # surely out of reach: no hypot
                        continue
                    d = math.hypot(dx, dy) - ri - radii[j]
                    if d < reach:
                        w = cnt  # insertion sort by index: a handful of neighbours
                        while w > 0 and near_j[w - 1] > j:
                            near_j[w], near_d[w] = near_j[w - 1], near_d[w - 1]
                            w -= 1
                        near_j[w], near_d[w] = j, d
                        cnt += 1
        # pushes in the reference's canonical order: UAVs, static obstacles, merged ellipses
        for u in range(cnt):
            j = near_j[u]
            _push(acc, near_d[u], pos[j, 0], pos[j, 1], xi, yi, ri, hx, hy, si, True, heading[j, 0], heading[j, 1],
                  speed[j], cos_a, sin_a, params, 1.0)
        fx, fy = (xi - gx0) / cell, (yi - gy0) / cell
        lo_item, hi_item = 0, 0
        if 0.0 <= fx < gnx and 0.0 <= fy < gny:  # outside the grid no obstacle is in reach
            c = int(fy) * gnx + int(fx)
            lo_item, hi_item = int(grid_start[c]), int(grid_start[c + 1])
        everything = ri > grid_radius  # a UAV larger than the grid was built for checks every obstacle
        if everything:
            lo_item, hi_item = 0, n_obstacles
        for u in range(lo_item, hi_item):
            k = u if everything else int(grid_items[u])
            dx, dy = xi - bound[k, 0], yi - bound[k, 1]
            lim = reach + bound[k, 2] + ri
            if dx * dx + dy * dy > lim * lim * PREFILTER or not math.hypot(dx, dy) - bound[k, 2] - ri < reach:
                continue
            dropped = False  # one of a blocking pair this UAV sees as its merged ellipse
            for b in range(n_pairs):
                if user[b, i] and (int(ell[b, 0]) == k or int(ell[b, 1]) == k):
                    dropped = True
                    break
            if dropped:
                continue
            row = int(index[2 * k + 1])  # among the circles or among the polygons
            if index[2 * k] == 1.0:
                relx, rely = xi - discs[row, 0], yi - discs[row, 1]
                nrm = math.hypot(relx, rely)
                ux, uy = (relx / nrm, rely / nrm) if nrm > 0 else (1.0, 0.0)
                surf = nrm - discs[row, 2]
                tx, ty = discs[row, 0] + discs[row, 2] * ux, discs[row, 1] + discs[row, 2] * uy
            else:
                surf, tx, ty = _hull_surface(xi, yi, hulls, row)
            d = surf - ri
            if d < reach:
                fade = 1.0
                if goal_fade:  # the clearance the UAV would have at its goal, as the reference measures it
                    if index[2 * k] == 1.0:
                        g_surf = math.hypot(goals[i, 0] - discs[row, 0], goals[i, 1] - discs[row, 1]) - discs[row, 2]
                    else:
                        g_surf, _, _ = _hull_surface(goals[i, 0], goals[i, 1], hulls, row)
                    fade = _goal_fade(d, g_surf - ri, goal_dist, threshold)
                _push(acc, d, tx, ty, xi, yi, ri, hx, hy, si, False, 0.0, 0.0, 0.0,
                      cos_a, sin_a, params, fade)
        for b in range(n_pairs):
            if user[b, i]:
                _push(acc, e_work[b, i, 0], e_work[b, i, 1], e_work[b, i, 2], xi, yi, ri, hx, hy, si, False,
                      0.0, 0.0, 0.0, cos_a, sin_a, params, 1.0)
        field[i, 0] += acc[0]
        field[i, 1] += acc[1]

    # field -> desired velocity -> autopilot force (fields.field_to_force, base.steer_force)
    for i in range(n):
        fn = math.hypot(field[i, 0], field[i, 1])
        fd = fn if fn > 0 else 1.0
        scale = speeds[i] * min(fn, 1.0)
        vx, vy = field[i, 0] / fd * scale, field[i, 1] / fd * scale
        ax, ay = (vx - vel[i, 0]) / response, (vy - vel[i, 1]) / response
        k = 1.0  # the thrust limit: a demand surely below it (most steps) needs no hypot
        if not ax * ax + ay * ay <= max_accel * max_accel * BELOW:  # NaN and inf take the exact path
            an = math.hypot(ax, ay)
            # np.maximum / np.minimum propagate NaN, builtin max / min may not
            k = min(1.0, max_accel / max(an, 1e-12)) if an == an else an
        out[i, 0], out[i, 1] = masses[i] * (ax * k), masses[i] * (ay * k)
