"""Separation: the smallest surface-to-surface gap from each flying UAV to any other flying
UAV or any obstacle's true shape, measured after every control step, and what the
metrics make of it (minimum per UAV, the smallest gap of each step, threshold entries).

Two implementations of one definition:

- ``separations`` / ``separation_history`` / ``threshold_entries``: numpy, the readable
  reference (k-d trees beyond a few hundred pairs);
- ``SeparationMeter``: compiled (numba), one call per control step inside the flight
  loop, streaming, so the flight need not keep every step to measure it exactly
  (``fly(record_every=K)``). Uniform grids over UAVs (rebuilt each step) and over
  obstacles (built once) search outward ring by ring until no unseen body can be closer,
  so the answer is exact. Where the reference compares everything (at most
  ``DENSE_PAIRS`` pairs) the meter does too, with the same operations in the same order:
  bit for bit the reference there (tested); beyond it both are exact minima of the same
  per-pair gaps (the reference's k-d tree measures centre distances its own way, so the
  last bit can differ).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from fepf_pymunk.controllers.kernel import _hull_surface
from fepf_pymunk.geometry import norm2
from fepf_pymunk.world import WorldSpec

NEAREST_CANDIDATES = 6  # centres each UAV is checked against before any fallback (reference)
DENSE_PAIRS = 256       # up to this many pairs, comparing everything is cheaper than a tree or grid
SEPARATION_CHUNK_ROWS = 50_000  # (step, UAV) rows measured against the obstacles at once (reference)
GRID_MAX_CELLS = 1 << 18        # the meter's obstacle grid has at most this many cells
GRID_MARGIN = 1e-6              # relative rounding guard of the grids (they only pre-select)


# ----------------------------------------------------------------- the numpy reference
def separations(positions: np.ndarray, radii: np.ndarray, active: np.ndarray,
                world: WorldSpec) -> np.ndarray:
    """Smallest surface-to-surface gap from each active UAV to any other active UAV or any
    obstacle's true shape, never negative; inactive UAVs get +inf.

    Exact, but not dense: each UAV is checked against its few nearest centres (k-d tree)
    and only rows whose answer those cannot prove are compared with everything.
    """
    idx = np.flatnonzero(active)
    out = np.full(len(positions), np.inf)
    if len(idx) == 0:
        return out
    p, r = positions[idx], radii[idx]
    best = _nearest_uav_gap(p, r)
    obstacles = world.obstacle_set
    if len(obstacles):
        best = np.minimum(best, _nearest_obstacle_gap(p, r, obstacles))
    out[idx] = np.maximum(best, 0.0)
    return out


def _nearest_uav_gap(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    n = len(p)
    if n < 2:
        return np.full(n, np.inf)
    if n * n <= DENSE_PAIRS:
        gap = norm2(p[:, None] - p[None]) - r[:, None] - r[None]
        np.fill_diagonal(gap, np.inf)
        return gap.min(axis=1)
    k = min(n, NEAREST_CANDIDATES + 1)
    d, j = cKDTree(p).query(p, k=k)
    d, j = d[:, 1:], j[:, 1:]  # the first hit is the UAV itself
    best = (d - r[:, None] - r[j]).min(axis=1)
    if k < n:  # anyone beyond the k-th centre is at least this far away
        loose = np.flatnonzero(best > d[:, -1] - r - r.max())
        if len(loose):
            gap = np.linalg.norm(p[loose, None] - p[None], axis=2) - r[loose, None] - r[None]
            gap[np.arange(len(loose)), loose] = np.inf
            best[loose] = gap.min(axis=1)
    return best


def _nearest_obstacle_gap(p: np.ndarray, r: np.ndarray, obstacles) -> np.ndarray:
    n, m = len(p), len(obstacles)
    if n * m <= DENSE_PAIRS:
        # exact for the obstacle whose enclosing circle is nearest, then only for those whose
        # enclosing circle is nearer than that answer: the rest cannot be closer
        lower = norm2(p[:, None] - obstacles.bound_center[None]) - obstacles.bound_radius[None] - r[:, None]
        first = np.argmin(lower, axis=1)
        surf, _ = obstacles.surface_pairs(p, first, hull=False)
        best = surf - r
        ui, ki = np.nonzero(lower < best[:, None])
        keep = ki != first[ui]
        if keep.any():
            ui, ki = ui[keep], ki[keep]
            surf, _ = obstacles.surface_pairs(p[ui], ki, hull=False)
            np.minimum.at(best, ui, surf - r[ui])
        return best
    k = min(m, NEAREST_CANDIDATES)
    d, kk = obstacles.bound_tree.query(p, k=k)
    d, kk = d.reshape(n, k), kk.reshape(n, k)
    surf, _ = obstacles.surface_pairs(np.repeat(p, k, axis=0), kk.ravel(), hull=False)
    best = (surf.reshape(n, k) - r[:, None]).min(axis=1)
    if k < m:  # obstacles beyond the k-th centre are at least this far away
        loose = np.flatnonzero(best > d[:, -1] - obstacles.bound_radius.max() - r)
        if len(loose):
            best[loose] = obstacles.clearance(p[loose], r[loose]).min(axis=1)
    return best


def separation_history(positions: np.ndarray, radii: np.ndarray, active: np.ndarray,
                       world: WorldSpec) -> np.ndarray:
    """``separations`` for every step of a flight at once: (T+1, N) from positions (T+1, N, 2)
    and the (T+1, N) mask of who was flying; the same exact per-pair gaps and minima as
    step-by-step, bit for bit (tested)."""
    steps, n = active.shape
    best = np.full((steps, n), np.inf)  # stays inf where nobody is flying
    if n > 1:
        if n * n <= DENSE_PAIRS:
            gap = norm2(positions[:, :, None] - positions[:, None]) - radii[:, None] - radii[None]
            pair_on = active[:, :, None] & active[:, None, :]
            pair_on[:, np.arange(n), np.arange(n)] = False
            best = np.where(pair_on, gap, np.inf).min(axis=2)
        else:
            for t in range(steps):
                idx = np.flatnonzero(active[t])
                if len(idx) > 1:
                    best[t, idx] = _nearest_uav_gap(positions[t, idx], radii[idx])
    obstacles = world.obstacle_set
    t_of, i_of = np.nonzero(active)
    if len(obstacles):
        for lo in range(0, len(t_of), SEPARATION_CHUNK_ROWS):
            t, i = t_of[lo:lo + SEPARATION_CHUNK_ROWS], i_of[lo:lo + SEPARATION_CHUNK_ROWS]
            best[t, i] = np.minimum(best[t, i], _nearest_obstacle_gap(positions[t, i], radii[i], obstacles))
    return np.maximum(best, 0.0)


def threshold_entries(sep: np.ndarray, active: np.ndarray, threshold: float) -> np.ndarray:
    """Entries of each UAV into the threshold (N,): below it at the start, or a flying
    step below it after a step above it; a UAV that stops flying keeps its last state."""
    below = sep < threshold
    steps = np.arange(len(sep))[:, None]
    last = np.maximum.accumulate(np.where(active, steps, 0), axis=0)  # last flying step so far
    prev = np.take_along_axis(below, np.vstack([np.zeros((1, sep.shape[1]), dtype=int), last[:-1]]), axis=0)
    entering = active[1:] & below[1:] & ~prev[1:]
    return below[0].astype(int) + entering.sum(axis=0)


# ------------------------------------------------------------------ the compiled meter
@njit(cache=True, _nrt=False)
def _obstacle_surface(px, py, k, kind, circles, outlines):
    """ObstacleSet.surface_pairs(hull=False) for one point and obstacle k: signed distance."""
    row = kind[k, 1]
    if kind[k, 0] == 1:
        return math.hypot(px - circles[row, 0], py - circles[row, 1]) - circles[row, 2]
    d, _, _ = _hull_surface(px, py, outlines, row)
    return d


@njit(cache=True, _nrt=False)
def _lower(px, py, r, k, bound):
    """A lower bound of UAV-to-obstacle-k gaps: from the enclosing circle (as the reference)."""
    return math.hypot(px - bound[k, 0], py - bound[k, 1]) - bound[k, 2] - r


@njit(cache=True, _nrt=False)
def _obstacle_gap_dense(px, py, r, kind, circles, outlines, bound):
    """_nearest_obstacle_gap's dense branch for one UAV, the same operations in order."""
    m = bound.shape[0]
    first, low_first = 0, np.inf
    for k in range(m):
        low = _lower(px, py, r, k, bound)
        if low < low_first:  # np.argmin: the first smallest
            first, low_first = k, low
    best0 = _obstacle_surface(px, py, first, kind, circles, outlines) - r
    best = best0
    for k in range(m):
        if k != first and _lower(px, py, r, k, bound) < best0:
            best = min(best, _obstacle_surface(px, py, k, kind, circles, outlines) - r)
    return best


@njit(cache=True, _nrt=False)
def _obstacle_gap_grid(px, py, r, kind, circles, outlines, bound, grid, start, items, seen, stamp):
    """The exact nearest gap through the obstacle grid: rings of cells outward until every
    obstacle not yet seen is provably farther than the best gap found."""
    x0, y0, cell, nx, ny = grid[0], grid[1], grid[2], int(grid[3]), int(grid[4])
    fx, fy = (px - x0) / cell, (py - y0) / cell
    best = np.inf
    if not (fx >= 0.0 and fy >= 0.0 and fx < nx and fy < ny):  # outside the grid: everything
        for k in range(bound.shape[0]):
            if _lower(px, py, r, k, bound) < best:
                best = min(best, _obstacle_surface(px, py, k, kind, circles, outlines) - r)
        return best
    cx, cy = int(fx), int(fy)
    ring_max = max(max(cx, nx - 1 - cx), max(cy, ny - 1 - cy))
    for ring in range(ring_max + 1):
        if ring > 0 and (ring - 1) * cell - r >= best:
            break  # an obstacle listed in no cell within ring - 1 is at least this far away
        for gy in range(cy - ring, cy + ring + 1):
            if gy < 0 or gy >= ny:
                continue
            edge_row = gy == cy - ring or gy == cy + ring
            step = 1 if edge_row else 2 * ring
            gx = cx - ring
            while gx <= cx + ring:
                if 0 <= gx < nx:
                    c = gy * nx + gx
                    for q in range(start[c], start[c + 1]):
                        k = items[q]
                        if seen[k] != stamp:
                            seen[k] = stamp
                            if _lower(px, py, r, k, bound) < best:
                                best = min(best, _obstacle_surface(px, py, k, kind, circles, outlines) - r)
                gx += step if step > 0 else 1
    return best


@njit(cache=True, _nrt=False)
def _uav_gaps_dense(pos, radii, flying_idx, n_fly, gaps):
    """_nearest_uav_gap's dense branch: row i's min over j of (|p_i - p_j| - r_i) - r_j."""
    for a in range(n_fly):
        i = flying_idx[a]
        best = np.inf
        for b in range(n_fly):
            if b != a:
                j = flying_idx[b]
                g = math.hypot(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]) - radii[i] - radii[j]
                best = min(best, g)
        gaps[i] = best


@njit(cache=True, _nrt=False)
def _uav_gaps_grid(pos, radii, flying_idx, n_fly, r_max, gaps, cell_of, start, items):
    """Every flying UAV's nearest UAV gap through a grid rebuilt for this step (a counting
    sort of the flying UAVs into about one cell per UAV), ring by ring outward."""
    xlo, ylo, xhi, yhi = np.inf, np.inf, -np.inf, -np.inf
    for a in range(n_fly):
        i = flying_idx[a]
        xlo, xhi = min(xlo, pos[i, 0]), max(xhi, pos[i, 0])
        ylo, yhi = min(ylo, pos[i, 1]), max(yhi, pos[i, 1])
    side = max(xhi - xlo, yhi - ylo)
    cells_per_side = max(1, int(math.sqrt(n_fly)))
    cell = max(side / cells_per_side, 1e-9) * (1.0 + GRID_MARGIN)
    nx = min(cells_per_side, int((xhi - xlo) / cell) + 1)
    ny = min(cells_per_side, int((yhi - ylo) / cell) + 1)
    for c in range(nx * ny + 1):
        start[c] = 0
    for a in range(n_fly):
        i = flying_idx[a]
        gx = min(int((pos[i, 0] - xlo) / cell), nx - 1)
        gy = min(int((pos[i, 1] - ylo) / cell), ny - 1)
        cell_of[a] = gy * nx + gx
        start[cell_of[a] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    for a in range(n_fly):  # in flying order within each cell
        c = cell_of[a]
        items[start[c]] = a
        start[c] += 1
    for c in range(nx * ny, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
    for a in range(n_fly):
        i = flying_idx[a]
        c = cell_of[a]
        cx, cy = c % nx, c // nx
        best = np.inf
        ring_max = max(max(cx, nx - 1 - cx), max(cy, ny - 1 - cy))
        for ring in range(ring_max + 1):
            if ring > 0 and (ring - 1) * cell - radii[i] - r_max >= best:
                break  # a UAV in no cell within ring - 1 is at least this far away
            for gy in range(max(cy - ring, 0), min(cy + ring, ny - 1) + 1):
                edge_row = gy == cy - ring or gy == cy + ring
                gx = cx - ring
                while gx <= cx + ring:
                    if 0 <= gx < nx:
                        cc = gy * nx + gx
                        for q in range(start[cc], start[cc + 1]):
                            b = items[q]
                            if b != a:
                                j = flying_idx[b]
                                g = math.hypot(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]) - radii[i] - radii[j]
                                best = min(best, g)
                    gx += 1 if (edge_row or ring == 0) else 2 * ring
        gaps[i] = best


@njit(cache=True, _nrt=False)
def _measure(pos, flew, radii, r_max, kind, circles, outlines, bound, grid, start, items,
             seen, gaps, flying_idx, cell_of, ustart, uitems, dense_pairs):
    """One step's gaps (N,): never negative, +inf for a UAV not flying. Returns how many flew."""
    n = pos.shape[0]
    n_fly = 0
    for i in range(n):
        gaps[i] = np.inf
        if flew[i]:
            flying_idx[n_fly] = i
            n_fly += 1
    if n_fly > 1:
        if n_fly * n_fly <= dense_pairs:
            _uav_gaps_dense(pos, radii, flying_idx, n_fly, gaps)
        else:
            _uav_gaps_grid(pos, radii, flying_idx, n_fly, r_max, gaps, cell_of, ustart, uitems)
    m = bound.shape[0]
    if m > 0:
        dense = n_fly * m <= dense_pairs
        for a in range(n_fly):
            i = flying_idx[a]
            if dense:
                g = _obstacle_gap_dense(pos[i, 0], pos[i, 1], radii[i], kind, circles, outlines, bound)
            else:
                g = _obstacle_gap_grid(pos[i, 0], pos[i, 1], radii[i], kind, circles, outlines, bound,
                                       grid, start, items, seen, i + 1 + seen[m] * n)
            gaps[i] = min(gaps[i], g)
        seen[m] += 1  # the stamp base: no obstacle carries a stamp of this step yet
    for a in range(n_fly):
        i = flying_idx[a]
        gaps[i] = max(gaps[i], 0.0)
    return n_fly


@njit(cache=True, _nrt=False)
def _accumulate(gaps, flew, threshold, first, min_sep, entries, below_state):
    """Fold one step's gaps into the running metrics; returns the step's smallest gap."""
    smallest = np.inf
    for i in range(gaps.shape[0]):
        g = gaps[i]
        smallest = min(smallest, g)
        min_sep[i] = min(min_sep[i], g)
        below = g < threshold
        if first:
            entries[i] += below
            below_state[i] = below
        elif flew[i]:
            if below and not below_state[i]:
                entries[i] += 1
            below_state[i] = below
    return smallest


def _obstacle_grid(world: WorldSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR lists of the obstacles whose enclosing circle meets each cell of a grid over the
    region and every obstacle, with about one obstacle per cell."""
    obstacles = world.obstacle_set
    m = len(obstacles)
    if m == 0:
        return np.array([0.0, 0.0, 1.0, 1.0, 1.0]), np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64)
    centre, radius = obstacles.bound_center, obstacles.bound_radius
    w, h = world.size
    lo = np.minimum((centre - radius[:, None]).min(axis=0), 0.0)
    hi = np.maximum((centre + radius[:, None]).max(axis=0), (w, h))
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1]))
    per_side = max(1, math.ceil(math.sqrt(m)))
    while per_side * per_side > GRID_MAX_CELLS:
        per_side //= 2
    cell = extent / per_side * (1.0 + GRID_MARGIN)
    nx = max(1, math.ceil((hi[0] - lo[0]) / cell))
    ny = max(1, math.ceil((hi[1] - lo[1]) / cell))
    pad = GRID_MARGIN * (1.0 + extent)
    members: list[list[int]] = [[] for _ in range(nx * ny)]
    for k in range(m):  # once per world
        span = radius[k] + pad
        for gx in range(max(0, int((centre[k, 0] - span - lo[0]) / cell)),
                        min(nx - 1, int((centre[k, 0] + span - lo[0]) / cell)) + 1):
            for gy in range(max(0, int((centre[k, 1] - span - lo[1]) / cell)),
                            min(ny - 1, int((centre[k, 1] + span - lo[1]) / cell)) + 1):
                qx = min(max(centre[k, 0], lo[0] + gx * cell), lo[0] + (gx + 1) * cell)
                qy = min(max(centre[k, 1], lo[1] + gy * cell), lo[1] + (gy + 1) * cell)
                if math.hypot(qx - centre[k, 0], qy - centre[k, 1]) <= span:
                    members[gy * nx + gx].append(k)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(c) for c in members])
    items = np.array([k for c in members for k in c], dtype=np.int64)
    return np.array([lo[0], lo[1], cell, nx, ny], dtype=float), start, items


# The meter's arrays packed into one float and one int array, so that the per-step call
# takes four arguments (numba's dispatch costs about 0.2 us per argument). The int array
# starts with a header: where each packed array begins (floats, then ints; the next one's
# start is its end), then the dimensions and the step counter.
F_RADII, F_CIRCLES, F_OUTLINES, F_BOUND, F_GRID, F_GAPS, F_MIN, F_LOG, F_SCALARS, F_END = range(10)
I_KIND, I_START, I_ITEMS, I_SEEN, I_FLYING, I_CELL, I_USTART, I_UITEMS, I_ENTRIES, I_BELOW, I_END = range(11)
H_FLOATS = 0                      # header: float offsets (F_END + 1 of them)
H_INTS = H_FLOATS + F_END + 1     # int offsets (I_END + 1)
H_N = H_INTS + I_END + 1          # UAVs
H_EDGES = H_N + 1                 # edges of the padded outlines
H_STEP = H_N + 2                  # states measured so far
HEADER = H_N + 3
S_R_MAX, S_THRESHOLD = range(2)   # the scalars


def _pack(parts: list[np.ndarray], dtype, base: int = 0) -> tuple[np.ndarray, list[int]]:
    offsets = list(base + np.cumsum([0] + [p.size for p in parts]))
    return (np.concatenate([np.asarray(p, dtype=dtype).ravel() for p in parts]) if parts else np.zeros(0, dtype)), offsets


@njit(cache=True, _nrt=False)
def meter_step(pos, flew, f, ints):
    """Measure one state into the packed meter (``SeparationMeter``): the step's gaps, and
    the running minimum per UAV, smallest gap of the step and threshold entries."""
    n, n_edges = ints[H_N], ints[H_EDGES]
    fo, io = ints[H_FLOATS:H_FLOATS + F_END + 1], ints[H_INTS:H_INTS + I_END + 1]
    radii = f[fo[F_RADII]:fo[F_RADII + 1]]
    circles = f[fo[F_CIRCLES]:fo[F_CIRCLES + 1]].reshape(((fo[F_CIRCLES + 1] - fo[F_CIRCLES]) // 3, 3))
    n_out = (fo[F_OUTLINES + 1] - fo[F_OUTLINES]) // (4 * max(n_edges, 1))
    outlines = f[fo[F_OUTLINES]:fo[F_OUTLINES + 1]].reshape((2, n_out, max(n_edges, 1), 2))
    bound = f[fo[F_BOUND]:fo[F_BOUND + 1]].reshape(((fo[F_BOUND + 1] - fo[F_BOUND]) // 3, 3))
    grid = f[fo[F_GRID]:fo[F_GRID + 1]]
    gaps = f[fo[F_GAPS]:fo[F_GAPS + 1]]
    min_sep = f[fo[F_MIN]:fo[F_MIN + 1]]
    log = f[fo[F_LOG]:fo[F_LOG + 1]]
    scalars = f[fo[F_SCALARS]:fo[F_SCALARS + 1]]
    m = bound.shape[0]
    kind = ints[io[I_KIND]:io[I_KIND + 1]].reshape((m, 2))
    step = ints[H_STEP]
    if step >= log.shape[0] or pos.shape[0] != n or flew.shape[0] != n or pos.shape[1] != 2:
        raise ValueError("meter_step: one row per UAV, and no more states than the meter was built for")
    _measure(pos, flew, radii, scalars[S_R_MAX], kind, circles, outlines, bound, grid,
             ints[io[I_START]:io[I_START + 1]], ints[io[I_ITEMS]:io[I_ITEMS + 1]], ints[io[I_SEEN]:io[I_SEEN + 1]],
             gaps, ints[io[I_FLYING]:io[I_FLYING + 1]], ints[io[I_CELL]:io[I_CELL + 1]],
             ints[io[I_USTART]:io[I_USTART + 1]], ints[io[I_UITEMS]:io[I_UITEMS + 1]], DENSE_PAIRS)
    log[step] = _accumulate(gaps, flew, scalars[S_THRESHOLD], step == 0, min_sep,
                            ints[io[I_ENTRIES]:io[I_ENTRIES + 1]], ints[io[I_BELOW]:io[I_BELOW + 1]])
    ints[H_STEP] = step + 1


class SeparationMeter:
    """The separation metrics of one flight, measured state by state (compiled).

    ``measure(positions, flew)`` once per state, the first being the start; ``flew`` is
    who flew into that state (at the start: everyone). Afterwards ``min_separation``
    (N,), ``log[:steps]`` (the smallest gap of each state) and ``entries`` (threshold
    entries per UAV) hold what ``separation_history`` + ``threshold_entries`` give for the
    whole flight. ``floats`` and ``ints`` are the packed arrays ``meter_step`` takes.
    """

    def __init__(self, world: WorldSpec, threshold: float, max_states: int):
        obstacles = world.obstacle_set
        n, m = len(world.uavs), len(obstacles)
        radii = np.array([u.radius for u in world.uavs], dtype=float)
        circle_row, poly_row = obstacles._rows
        kind = np.stack([circle_row >= 0, np.where(circle_row >= 0, circle_row, poly_row)], axis=1).reshape(-1, 2)
        circles = np.concatenate([obstacles.circle_center.reshape(-1, 2), obstacles.circle_radius.reshape(-1, 1)],
                                 axis=1)
        outlines = obstacles.outlines
        edges = outlines.a.shape[1] if len(outlines) else 1
        packed_outlines = np.stack([outlines.a, outlines.b]) if len(outlines) else np.zeros((2, 0, edges, 2))
        bound = np.concatenate([obstacles.bound_center.reshape(-1, 2), obstacles.bound_radius.reshape(-1, 1)], axis=1)
        grid, start, items = _obstacle_grid(world)
        float_parts = [radii, circles, packed_outlines, bound, grid, np.zeros(n), np.full(n, np.inf),
                       np.full(max_states, np.inf), np.array([radii.max(), float(threshold)])]
        int_parts = [kind, start, items, np.zeros(m + 1), np.zeros(n), np.zeros(n), np.zeros(n + 2), np.zeros(n),
                     np.zeros(n), np.zeros(n)]
        self.floats, f_off = _pack(float_parts, float)
        body, i_off = _pack(int_parts, np.int64, base=HEADER)
        header = np.zeros(HEADER, dtype=np.int64)
        header[H_FLOATS:H_FLOATS + F_END + 1] = f_off
        header[H_INTS:H_INTS + I_END + 1] = i_off
        header[H_N], header[H_EDGES] = n, edges
        self.ints = np.concatenate([header, body])
        self._f_off, self._i_off = f_off, i_off

    def _floats(self, k: int) -> np.ndarray:
        return self.floats[self._f_off[k]:self._f_off[k + 1]]

    def _ints(self, k: int) -> np.ndarray:
        return self.ints[self._i_off[k]:self._i_off[k + 1]]

    @property
    def steps(self) -> int:
        return int(self.ints[H_STEP])

    @property
    def min_separation(self) -> np.ndarray:
        return self._floats(F_MIN)

    @property
    def log(self) -> np.ndarray:
        return self._floats(F_LOG)

    @property
    def entries(self) -> np.ndarray:
        return self._ints(I_ENTRIES)

    def measure(self, positions: np.ndarray, flew: np.ndarray) -> np.ndarray:
        """Measure one state; returns its gaps (scratch, overwritten by the next call)."""
        meter_step(positions, flew, self.floats, self.ints)
        return self._floats(F_GAPS)
