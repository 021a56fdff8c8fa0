"""The Gymnasium single-agent view (docs/environment.md): one learner among UAVs flown by a
named controller (FEPF1 by default), on the parallel environment."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from fepf_pymunk.env.parallel import UavParallelEnv


class SingleUavEnv(gym.Env):
    """``learner`` learns; the other agents are flown by ``controller``. The episode ends
    when the learner arrives (terminated) or the flight ends first (truncated)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, world=None, *, learner: str = "uav0", controller: str = "fepf1", render_mode: str | None = None,
                 **kwargs):
        self.parallel = UavParallelEnv(world, controller=controller, learners=[learner], render_mode=render_mode,
                                       **kwargs)
        self.learner = learner
        self.render_mode = render_mode
        self.observation_space = self.parallel.observation_space(learner)
        self.action_space = self.parallel.action_space(learner)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.parallel.reset(seed=seed, options=options)
        if self.learner not in obs:   # it starts parked (at its goal): a zero observation
            return np.zeros(self.parallel.spec.size, np.float32), {}
        return obs[self.learner], infos[self.learner]

    def step(self, action):
        obs, rewards, terminations, truncations, infos = self.parallel.step({self.learner: action})
        a = self.learner
        ended = a not in self.parallel.agents
        return obs[a], rewards[a], terminations[a], truncations[a] or (ended and not terminations[a]), infos[a]

    def render(self):
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()


__all__ = ["SingleUavEnv"]
