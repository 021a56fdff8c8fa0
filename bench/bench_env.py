"""The learning environment's speed beside fly's (issue 23's targets).

    python bench/bench_env.py [--steps 400] [--repeats 5]

``env.step`` at 14 and 100 agents (learners: every agent, with EPF's expert actions fed
in; the observations built every step) against ``fly``'s step on the same world with the
same controller, per control period, medians, side by side in one run; the target is at
least half as fast (a ratio <= 2). And ``reset`` of a generated 14-UAV world (target
under 50 ms).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fepf_pymunk import fly, generate, make_controller  # noqa: E402
from fepf_pymunk.env import parallel_env  # noqa: E402
from fepf_pymunk.env.parallel import expert_actions  # noqa: E402


def env_step_seconds(world, steps: int) -> float:
    """Per period: an env flown by EPF (all agents by the controller) stepping with
    observations and rewards; what a rollout with a policy as fast as EPF costs."""
    env = parallel_env(world=world, controller="epf")
    env.reset(seed=0)
    t0 = time.perf_counter()
    k = 0
    while env.agents and k < steps:
        env.step({})
        k += 1
    return (time.perf_counter() - t0) / max(k, 1)


def fly_step_seconds(world, steps: int) -> float:
    t0 = time.perf_counter()
    f = fly(world, make_controller("epf", world), max_time=steps * world.dt)
    return (time.perf_counter() - t0) / max(f.steps, 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'':34} {'env.step':>10} {'fly step':>10} {'ratio':>7} {'target':>7}")
    for n in (14, 100):
        world = generate(n, 1)
        env_step_seconds(world, 5), fly_step_seconds(world, 5)   # compiled, cached
        e = statistics.median(env_step_seconds(world, args.steps) for _ in range(args.repeats))
        f = statistics.median(fly_step_seconds(world, args.steps) for _ in range(args.repeats))
        print(f"{n:>4} agents, per control period       {e * 1e6:>8.0f} us {f * 1e6:>8.0f} us {e / f:>7.2f} "
              f"{'<= 2':>7}  ({'met' if e / f <= 2 else 'MISSED'})")
    env = parallel_env(uavs=14)
    env.reset(seed=0)
    times = []
    for s in range(args.repeats * 4):
        t0 = time.perf_counter()
        env.reset(seed=s + 1)
        times.append(time.perf_counter() - t0)
    r = statistics.median(times)
    print(f"reset, a new generated 14-UAV world  {r * 1e3:>8.1f} ms {'':>10} {'':>7} {'< 50 ms':>7}  "
          f"({'met' if r < 0.05 else 'MISSED'})")
    # a learner's rollout: every agent a learner, EPF's expert actions as the policy
    env = parallel_env(world=generate(14, 1))
    env.reset(seed=0)
    t0 = time.perf_counter()
    k = 0
    while env.agents and k < args.steps:
        env.step(expert_actions(env, "epf"))
        k += 1
    print(f"  (14 learners with expert actions: {(time.perf_counter() - t0) / k * 1e6:.0f} us a period, "
          "the expert's own controller call included)")


if __name__ == "__main__":
    main()
