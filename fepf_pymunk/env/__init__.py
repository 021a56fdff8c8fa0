"""Layer 7, ``env`` (between ``evaluation`` and the public API): the simulator as a learning environment — a PettingZoo ``ParallelEnv``
on the same physics, worlds, disturbances and metrics (``parallel``), the agents'
observations (``observation``), a Gymnasium single-agent view (``single``) and
``expert_actions``: what a named controller would do.

    from fepf_pymunk.env import parallel_env
    env = parallel_env(world="worlds/head-on.toml")
    observations, infos = env.reset(seed=0)

May import: every layer below the public API. PettingZoo and Gymnasium are the ``env``
extra: importing this package needs them.
"""

import gymnasium

from fepf_pymunk.env.parallel import UavParallelEnv, default_reward, expert_actions, parallel_env
from fepf_pymunk.env.single import SingleUavEnv

SINGLE_UAV_ID = "fepf_pymunk/SingleUav-v0"   # gymnasium.make(SINGLE_UAV_ID, world=...)
if SINGLE_UAV_ID not in gymnasium.registry:
    gymnasium.register(id=SINGLE_UAV_ID, entry_point="fepf_pymunk.env.single:SingleUavEnv")

__all__ = ["SINGLE_UAV_ID", "SingleUavEnv", "UavParallelEnv", "default_reward", "expert_actions", "parallel_env"]
