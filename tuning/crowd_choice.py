"""How the crowd rules' parameters were chosen (controllers/cooperation.py, docs/crowds.md):
each parameter in turn over a few values around the others' current choice, on the GA's
training crowds only (worlds/crowd-training: never the suite or the validation set),
flown by FEPF1's genome with the rules on, with and without the safety filter.

    python -m tuning.crowd_choice [--rounds 1] [--workers 2] --out results/crowd-choice.csv

A setting scores by what matters first: the UAVs not home (with or without the filter),
then the contacts without the filter, then the mean makespan over each world's bound; a
value replaces the current one only when it scores better. Every flight is a CSV row.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TRAINING = ROOT / "worlds" / "crowd-training"
VALUES = {"horizon": (2.0, 3.0, 4.0), "urgency_s": (1.0, 1.5, 2.5), "strength": (1.5, 2.0, 3.0),
          "safe_miss": (1.5, 2.0, 3.0), "personal": (0.5, 1.0, 1.5), "personal_strength": (5.0, 10.0, 20.0),
          "follow_cos": (0.3, 0.5, 0.7)}
COLUMNS = ("setting", "world", "shield", "uavs", "arrived", "contacts", "deadlocks", "makespan_s", "bound_s")


def fly_one(task: tuple) -> dict:
    """One (cooperation, world, filter) flight -> a row."""
    from fepf_pymunk import fly, load_world
    from fepf_pymunk.controllers.cooperation import Cooperation
    from fepf_pymunk.controllers.fepf import Fepf
    from fepf_pymunk.evaluation.metrics import summarize
    from fepf_pymunk.fuzzy.params import SHIPPED, load_params
    from fepf_pymunk.simulation.routes import lower_bounds
    from fepf_pymunk.simulation.shield import Shielded
    setting, path, shield = task
    world = load_world(path)
    params = load_params(SHIPPED["fepf1-nocrowd"])
    controller = Fepf.build(world, replace(params, design=replace(params.design, cooperation="crowd")),
                            name="fepf1-crowd", cooperation=Cooperation(**dict(setting)))
    s = summarize(fly(world, Shielded(controller) if shield else controller, seed=0))
    bound = float((lower_bounds(world) / world.speeds).max())
    return {"setting": repr(dict(setting)), "world": Path(path).stem, "shield": shield, "uavs": len(world.uavs),
            "arrived": s["arrived"], "contacts": s["contacts"], "deadlocks": s["deadlocks"],
            "makespan_s": s["makespan_s"], "bound_s": round(bound, 3)}


def score(rows: list[dict]) -> tuple:
    """(UAVs not home, contacts without the filter, mean makespan / bound with a missing
    makespan at max_time's ratio): smaller is better, in that order."""
    missing = sum(r["uavs"] - r["arrived"] for r in rows)
    contacts = sum(r["contacts"] for r in rows if not r["shield"])
    ratios = [r["makespan_s"] / r["bound_s"] if r["makespan_s"] is not None else 10.0 for r in rows]
    return missing, contacts, round(float(np.mean(ratios)), 4)


def main(argv: list[str] | None = None) -> int:
    from fepf_pymunk.controllers.cooperation import Cooperation
    from fepf_pymunk.util import atomic
    from fepf_pymunk.util.executors import make_map
    parser = argparse.ArgumentParser(prog="python -m tuning.crowd_choice", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    worlds = sorted(str(p) for p in TRAINING.glob("*.toml"))
    mapper = make_map(args.workers)
    current = {k: v for k, v in asdict(Cooperation()).items() if k in VALUES}
    rows: list[dict] = []
    cache: dict[tuple, tuple] = {}

    def evaluate(setting: dict) -> tuple:
        key = tuple(sorted(setting.items()))
        if key not in cache:
            new = mapper(fly_one, [(key, w, shield) for w in worlds for shield in (False, True)])
            rows.extend(new)
            cache[key] = score(new)
            atomic.write_csv(args.out, rows, COLUMNS)
            print(f"{setting}: {cache[key]}", flush=True)
        return cache[key]
    best = evaluate(current)
    for _ in range(args.rounds):
        for name, values in VALUES.items():
            for v in values:
                if v == current[name]:
                    continue
                trial = {**current, name: v}
                s = evaluate(trial)
                if s < best:
                    best, current = s, trial
    print(f"chosen: {current}: {best}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
