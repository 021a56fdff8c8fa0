"""The 1,000-UAV antipodal circle (issue 31): FEPF1 with the filter against ORCA, whole flights.

    python bench/bench_crowd.py [--uavs 1000] [--seed 1004] [--controllers fepf1+shield,fepf1-nocrowd+shield,orca]

One world (``generate --layout antipodal --uavs N --seed S``; the crowd suite's 1,000-UAV
circle, worlds/crowd/antipodal-05.toml, is seed 1004: the default), each controller flown once in a
fresh process of its own after an untimed 24-UAV flight (the kernels compiled): wall time
of the whole ``fly`` [s], UAVs home, contacts, deadlocks at the end, makespan [s] and path
over their lower bounds. The last controller named is the reference: every other row
prints its wall time and makespan over the reference's. Targets (issue 31): every UAV
home, no contact, makespan at most ORCA's, under 60 s of wall time on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SNIPPET = """
import json, sys, time
import numpy as np
from fepf_pymunk import fly, make_controller
from fepf_pymunk.evaluation.metrics import summarize
from fepf_pymunk.world.crowds import Crowd, generate_crowd
n, seed, name = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
small, _ = generate_crowd(Crowd("antipodal", 24), seed)
fly(small, make_controller(name, small))   # compiled, warm
world, _ = generate_crowd(Crowd("antipodal", n), seed)
t0 = time.perf_counter()
flight = fly(world, make_controller(name, world))
wall = time.perf_counter() - t0
s = summarize(flight)
# the open circle's lower bounds: each UAV's straight line (no obstacle), at its speed limit
d = np.hypot(*(np.array([u.goal for u in world.uavs]) - np.array([u.start for u in world.uavs])).T)
v = np.array([u.speed for u in world.uavs])
print(json.dumps({"wall_s": wall, "home": s["arrived"], "uavs": len(world.uavs), "contacts": s["contacts"],
                  "deadlocks_at_end": s["deadlocks_at_end"], "makespan_s": s.get("makespan_s"),
                  "lb_makespan_s": float((d / v).max()), "path_over_lb": s["total_path_length_m"] / float(d.sum()),
                  "sim_time_s": s["sim_time_s"]}))
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uavs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1004)
    ap.add_argument("--controllers", default="fepf1+shield,fepf1-nocrowd+shield,orca")
    args = ap.parse_args(argv)
    names = args.controllers.split(",")
    rows = {}
    for name in names:
        out = subprocess.run([sys.executable, "-c", SNIPPET, str(args.uavs), str(args.seed), name], cwd=ROOT,
                             capture_output=True, text=True, check=True)
        rows[name] = json.loads(out.stdout.strip().splitlines()[-1])
    ref = rows[names[-1]]
    print(f"antipodal circle, {args.uavs} UAVs, seed {args.seed}: makespan bound {ref['lb_makespan_s']:.1f} s; "
          f"reference {names[-1]}")
    print(f"{'controller':<22} {'wall [s]':>9} {'x ref':>6} {'home':>11} {'contacts':>8} {'dl end':>6} "
          f"{'makespan [s]':>12} {'x ref':>6} {'x bound':>7} {'path/lb':>7}")
    for name, r in rows.items():
        span = r["makespan_s"]
        span_ratio = span / ref["makespan_s"] if span is not None and ref["makespan_s"] else None
        over_bound = None if span is None else span / r["lb_makespan_s"]
        print(f"{name:<22} {r['wall_s']:>9.1f} {r['wall_s'] / ref['wall_s']:>6.2f} {r['home']:>5}/{r['uavs']:<5} "
              f"{r['contacts']:>8} {r['deadlocks_at_end']:>6} "
              f"{'-' if span is None else f'{span:.1f}':>12} {'-' if span_ratio is None else f'{span_ratio:.2f}':>6} "
              f"{'-' if over_bound is None else f'{over_bound:.2f}':>7} {r['path_over_lb']:>7.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
