"""Shared helpers for the bench scripts: seeded random worlds and a tidy figure printer."""

from __future__ import annotations

import numpy as np

from fepf_pymunk.world.spec import Circle, Polygon, UavSpec, WorldSpec


def random_world(n_uavs: int, n_obstacles: int = 10, seed: int = 0, size: float = 300.0,
                 max_time: float = 60.0) -> WorldSpec:
    """UAVs on a ring crossing to the far side, circles and boxes in the middle: busy airspace."""
    rng = np.random.default_rng(seed)
    c = size / 2
    ring = 0.45 * size
    angles = np.linspace(0, 2 * np.pi, n_uavs, endpoint=False) + rng.uniform(-0.01, 0.01, n_uavs)
    uavs = []
    for i, a in enumerate(angles):
        start = (c + ring * np.cos(a), c + ring * np.sin(a))
        goal = (c - ring * np.cos(a + 0.3), c - ring * np.sin(a + 0.3))
        uavs.append(UavSpec(f"UAV{i + 1}", tuple(map(float, start)), tuple(map(float, goal)),
                            float(rng.uniform(0.2, 0.6)), float(rng.uniform(6.5, 7.5))))
    obstacles = []
    for k in range(n_obstacles):
        a, r = rng.uniform(0, 2 * np.pi), rng.uniform(0.05, 0.3) * size
        x, y = c + r * np.cos(a), c + r * np.sin(a)
        s = rng.uniform(3, 8)
        if k % 2:
            obstacles.append(Circle(f"obs{k}", center=(float(x), float(y)), radius=float(s)))
        else:
            box = ((x - s, y - s), (x + s, y - s), (x + s, y + s), (x - s, y + s))
            obstacles.append(Polygon(f"obs{k}", vertices=tuple((float(p), float(q)) for p, q in box)))
    return WorldSpec(f"bench-{n_uavs}", (size, size), 0.05, max_time, 1.0, tuple(uavs), tuple(obstacles))


def row(label: str, value: float, unit: str, ref_label: str, ref: float) -> str:
    return f"{label:<44} {value:>12.1f} {unit:<10} {ref_label:<28} {ref:>12.1f}   ratio {value / ref:6.3f}"


def bare_pymunk(world: WorldSpec, steps: int) -> float:
    """The pymunk floor, in sim seconds per wall second: every UAV of the world a body in
    one pymunk space with the obstacles (the airspace's own shapes), flying straight at
    its goal at full speed, stepped with the airspace's substeps and forces set before
    each substep, as a pymunk user would (batch call, Space.step); no controller, no
    Python callback, no bookkeeping."""
    import time

    import pymunk.batch as batch

    from fepf_pymunk.simulation.physics import AirSpace
    air = AirSpace(world)
    heading = np.array([u.goal for u in world.uavs]) - air.positions
    heading /= np.hypot(heading[:, 0], heading[:, 1])[:, None]
    air.velocities[:] = heading * np.array([u.speed for u in world.uavs])[:, None]
    air.step(np.zeros((len(world.uavs), 2)), world.dt)  # every UAV joins the space (no free mask)
    h = world.dt / air.substeps
    t0 = time.perf_counter()
    for _ in range(steps):
        for _ in range(air.substeps):
            batch.set_space_bodies(air.space, batch.BodyFields.FORCE, air._force_buffer)
            air.space.step(h)
    return steps * world.dt / (time.perf_counter() - t0)
