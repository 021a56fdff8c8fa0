"""A controller that is not one of ours: Helbing's social force model (Helbing and Molnar,
"Social force model for pedestrian dynamics", Phys. Rev. E 1995), for UAVs.

Each UAV relaxes toward full speed at its goal (or the route's next point) and is pushed
away from every UAV and obstacle near it by an exponential force A exp(-gap / B) along
the line between them. Fly it without touching fepf_pymunk (docs/extending.md)::

    python -m fepf_pymunk run worlds/head-on.toml --controller examples.social_force:make
"""

import numpy as np

RELAX_S = 0.5       # [s] how fast a UAV takes up its desired velocity
PUSH_N = 30.0       # [N] A: the push at zero gap
RANGE_M = 3.0       # [m] B: how fast the push fades with the gap
MAX_ACCEL = 20.0    # [m/s^2] the autopilot's thrust limit


class SocialForce:
    name = "social-force"

    def __call__(self, obs):
        to_goal = obs.goals - obs.positions
        dist = np.maximum(np.linalg.norm(to_goal, axis=1, keepdims=True), 1e-9)
        desired = to_goal / dist * np.minimum(obs.speeds[:, None], dist / RELAX_S)
        accel = (desired - obs.velocities) / RELAX_S
        # other flying UAVs: centre offsets, surface gaps, pushes along the line between them
        offset = obs.positions[:, None, :] - obs.positions[None, :, :]
        centre = np.maximum(np.linalg.norm(offset, axis=2), 1e-9)
        gap = centre - obs.radii[:, None] - obs.radii[None, :]
        seen = obs.active[None, :] & ~np.eye(len(obs.positions), dtype=bool) & (centre <= obs.sensing_range)
        push = np.where(seen, PUSH_N * np.exp(-gap / RANGE_M), 0.0)
        accel += (push[:, :, None] * offset / centre[:, :, None]).sum(axis=1) / obs.masses[:, None]
        if len(obs.obstacles):   # static obstacles: the nearest point of each true shape
            surface, nearest = obs.obstacles.surface(obs.positions, hull=False)
            away = obs.positions[:, None, :] - nearest
            norm = np.maximum(np.linalg.norm(away, axis=2, keepdims=True), 1e-9)
            strength = PUSH_N * np.exp(-(surface - obs.radii[:, None]) / RANGE_M)
            accel += (strength[:, :, None] * away / norm).sum(axis=1) / obs.masses[:, None]
        size = np.maximum(np.linalg.norm(accel, axis=1, keepdims=True), 1e-9)
        accel *= np.minimum(1.0, MAX_ACCEL / size)   # within the autopilot's thrust
        return obs.masses[:, None] * accel + obs.drag * obs.velocities   # the autopilot cancels its own drag


def make(world, params=None):
    """The factory fepf_pymunk calls: a controller for ``world``."""
    return SocialForce()
