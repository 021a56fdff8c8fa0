"""World files: the region, the UAVs and the static obstacles, as frozen dataclasses.

Units: metres, seconds, m/s; the origin is the lower-left corner of the region
[0, w] x [0, h]. Indices in error messages (``uav[0]``) count from 0 in file order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from fepf_pymunk.errors import InputError
from fepf_pymunk import limits
from fepf_pymunk.geometry import (convex_hull, ccw, dedupe_consecutive, distinct_count,
                                  self_intersection, signed_area)
from fepf_pymunk.schema import Table, read_toml

DEFAULT_GOAL_TOLERANCE = 1.0  # [m]


@dataclass(frozen=True)
class UavSpec:
    name: str
    start: tuple[float, float]  # [m]
    goal: tuple[float, float]   # [m]
    radius: float               # [m]
    speed: float                # velocity limit [m/s]


@dataclass(frozen=True)
class ObstacleSpec:
    """One static obstacle: a circle, a simple polygon (concave allowed) or a point cloud."""

    name: str
    kind: str                                    # "circle" | "polygon" | "points"
    center: tuple[float, float] = (0.0, 0.0)     # circle only [m]
    radius: float = 0.0                          # circle only [m]
    vertices: tuple[tuple[float, float], ...] = ()  # polygon vertices or cloud points [m]

    def outline(self) -> np.ndarray:
        """The true shape the physics builds: CCW polygon (a cloud is its hull)."""
        if self.kind == "polygon":
            return ccw(dedupe_consecutive(np.array(self.vertices)))
        return self.hull()

    def hull(self) -> np.ndarray:
        """The convex hull the controllers steer by (quickhull via scipy's Qhull)."""
        if self.kind == "circle":
            raise ValueError("a circle is its own hull")
        return convex_hull(np.array(self.vertices))


@dataclass(frozen=True)
class WorldSpec:
    name: str
    size: tuple[float, float]     # region width, height [m]
    dt: float                     # control period [s]
    max_time: float               # [s]
    goal_tolerance: float         # [m]
    uavs: tuple[UavSpec, ...]
    obstacles: tuple[ObstacleSpec, ...]
    source: str = "<memory>"      # the file it came from, for messages

    @cached_property
    def obstacle_set(self):
        from fepf_pymunk.obstacles import ObstacleSet
        return ObstacleSet.from_specs(self.obstacles)

    @property
    def max_radius(self) -> float:
        return max(u.radius for u in self.uavs)


def load_world(path: str | Path) -> WorldSpec:
    """Read and validate a world file; every problem raises one InputError line."""
    path = Path(path)
    return parse_world(read_toml(path), str(path), default_name=path.stem)


def parse_world(data: dict, source: str, default_name: str = "world") -> WorldSpec:
    top = Table(data, source, "")
    w = top.table("world")
    name = w.string("name", default_name)
    size = _in_range(w, "size", w.vec2("size", positive=True))
    dt = w.number("dt", positive=True)
    max_time = w.number("max_time", positive=True)
    tol = w.number("goal_tolerance", DEFAULT_GOAL_TOLERANCE, positive=True)
    w.finish()
    if dt > max_time:
        raise w.error("dt", f"must not exceed max_time ({max_time:g} s), got {dt:g}")
    shorter = min(size)
    if not limits.MIN_LENGTH_M <= tol <= shorter:
        raise w.error("goal_tolerance", f"must be between {limits.MIN_LENGTH_M:g} m and the region's shorter "
                                        f"side ({shorter:g} m), got {tol:g}")

    uavs = []
    largest = limits.MAX_UAV_RADIUS_FRACTION * shorter
    for i, t in enumerate(top.tables("uav")):
        uav = UavSpec(name=t.string("name", f"UAV{i + 1}"), start=t.vec2("start"), goal=t.vec2("goal"),
                      radius=t.number("radius", positive=True), speed=t.number("speed", positive=True))
        if not limits.MIN_LENGTH_M <= uav.radius <= largest:
            raise t.error("radius", f"must be between {limits.MIN_LENGTH_M:g} m and {largest:g} m "
                                    f"({limits.MAX_UAV_RADIUS_FRACTION:g} of the region's shorter side), "
                                    f"got {uav.radius:g}")
        t.finish()
        uavs.append(uav)
    if not uavs:
        raise InputError(source, "uav", "at least one [[uav]] is required")

    obstacles = [_parse_obstacle(t, i) for i, t in enumerate(top.tables("obstacle"))]
    top.finish()

    world = WorldSpec(name=name, size=size, dt=dt, max_time=max_time, goal_tolerance=tol,
                      uavs=tuple(uavs), obstacles=tuple(obstacles), source=source)
    _check_names(world)
    _check_placement(world)
    return world


def _parse_obstacle(t: Table, i: int) -> ObstacleSpec:
    name = t.string("name", f"obstacle{i + 1}")
    kinds = [k for k in ("circle", "polygon", "points") if t.has(k)]
    if len(kinds) != 1:
        raise InputError(t.path, t.where, "needs exactly one of circle, polygon or points"
                         + (f", got {' and '.join(kinds)}" if kinds else ""))
    kind = kinds[0]
    if kind == "circle":
        c = t.table("circle")
        spec = ObstacleSpec(name=name, kind=kind, center=_in_range(c, "center", c.vec2("center")),
                            radius=c.number("radius", positive=True, maximum=limits.MAX_COORDINATE_M))
        if spec.radius < limits.MIN_LENGTH_M:
            raise c.error("radius", f"must be at least {limits.MIN_LENGTH_M:g} m, got {spec.radius:g}")
        c.finish()
    else:
        raw = t.raw(kind)
        if isinstance(raw, list) and len(raw) > limits.MAX_POLYGON_VERTICES:
            raise t.error(kind, f"has {len(raw):,} points, more than the {limits.MAX_POLYGON_VERTICES:,} allowed "
                                f"(limits.MAX_POLYGON_VERTICES)")
        pts = t.points(kind)
        far = next((j for j, p in enumerate(pts) if max(abs(p[0]), abs(p[1])) > limits.MAX_COORDINATE_M), None)
        if far is not None:
            raise t.error(f"{kind}[{far}]", f"({pts[far][0]:g}, {pts[far][1]:g}) is beyond "
                                            f"{limits.MAX_COORDINATE_M:g} m of the origin (limits.MAX_COORDINATE_M)")
        arr = np.array(pts, dtype=float).reshape(-1, 2)
        if distinct_count(arr) < 3:
            raise t.error(kind, "needs at least 3 distinct points")
        if kind == "polygon":
            poly = dedupe_consecutive(arr)
            hit = self_intersection(poly) if abs(signed_area(poly)) > 1e-9 or len(poly) > 3 else None
            if hit is not None:
                raise t.error(kind, f"edges {hit[0]} and {hit[1]} intersect (self-intersecting polygon)")
            if abs(signed_area(poly)) <= 1e-9:
                raise t.error(kind, "has no area (its points are collinear)")
        else:
            try:
                convex_hull(arr)
            except ValueError as exc:
                raise t.error(kind, str(exc)) from None
        spec = ObstacleSpec(name=name, kind=kind, vertices=pts)
    t.finish()
    return spec


def _in_range(t: Table, key: str, v: tuple[float, float]) -> tuple[float, float]:
    """A point or size within limits.MAX_COORDINATE_M, where float64 resolves 1e-10 m."""
    if max(abs(v[0]), abs(v[1])) > limits.MAX_COORDINATE_M:
        raise t.error(key, f"({v[0]:g}, {v[1]:g}) is beyond {limits.MAX_COORDINATE_M:g} m (limits.MAX_COORDINATE_M: "
                           "past it float arithmetic no longer resolves the physics' steps)")
    return v


def _check_names(world: WorldSpec) -> None:
    seen: dict[str, str] = {}
    labelled = [(f"uav[{i}]", u.name) for i, u in enumerate(world.uavs)] + \
               [(f"obstacle[{i}]", o.name) for i, o in enumerate(world.obstacles)]
    for where, name in labelled:
        if name in seen:
            raise InputError(world.source, f"{where}.name", f"'{name}' is already used by {seen[name]}")
        seen[name] = where


def _check_placement(world: WorldSpec) -> None:
    """Starts and goals inside the region and clear of obstacles; start discs disjoint.

    Near-linear: only the (point, obstacle) pairs whose enclosing circle comes within the
    UAV's radius are measured exactly, and only start pairs a k-d tree finds within two
    radii are compared (a 1,000-UAV world with 429 obstacles validates in a fraction of a
    second and a few megabytes)."""
    w, h = world.size
    obstacles = world.obstacle_set
    radii = np.array([u.radius for u in world.uavs])
    for key in ("start", "goal"):
        pts = np.array([getattr(u, key) for u in world.uavs])
        outside = ~((pts >= 0).all(axis=1) & (pts[:, 0] <= w) & (pts[:, 1] <= h))
        if outside.any():
            i = int(np.argmax(outside))
            raise InputError(world.source, f"uav[{i}].{key}", f"({pts[i, 0]:g}, {pts[i, 1]:g}) is outside "
                             f"the region [0, {w:g}] x [0, {h:g}]")
        if len(obstacles):
            near = obstacles.bound_tree.query_ball_point(pts, obstacles.bound_radius.max() + radii + 1e-9)
            pi = np.repeat(np.arange(len(pts)), [len(c) for c in near])
            ki = np.array([k for c in near for k in c], dtype=int)
            if len(pi):
                dist, _ = obstacles.surface_pairs(pts[pi], ki, hull=False)
                bad = dist < radii[pi]
                if bad.any():
                    first = np.lexsort((ki[bad], pi[bad]))[0]  # the lowest UAV, then obstacle, as before
                    i, k = int(pi[bad][first]), int(ki[bad][first])
                    d = dist[bad][first]
                    what = "inside" if d < 0 else f"within the UAV's radius ({radii[i]:g} m) of"
                    raise InputError(world.source, f"uav[{i}].{key}", f"({pts[i, 0]:g}, {pts[i, 1]:g}) is {what} "
                                     f"obstacle[{k}] '{obstacles.names[k]}'")
    starts = np.array([u.start for u in world.uavs])
    pairs = cKDTree(starts).query_pairs(2 * float(radii.max()), output_type="ndarray") if len(starts) > 1 \
        else np.zeros((0, 2), dtype=int)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        gap = np.linalg.norm(starts[i] - starts[j], axis=1)
        overlap = gap < radii[i] + radii[j]
        if overlap.any():
            order = np.lexsort((j[overlap], i[overlap]))[0]  # the first pair in file order, as before
            i, j, g = int(i[overlap][order]), int(j[overlap][order]), gap[overlap][order]
            raise InputError(world.source, f"uav[{j}].start",
                             f"its disc overlaps the start disc of uav[{i}] '{world.uavs[i].name}' "
                             f"({g:g} m apart, radii {radii[i]:g} + {radii[j]:g} m)")
