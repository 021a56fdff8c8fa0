"""The safety filter's parameters chosen by measurement, on training worlds only.

    python -m tuning.shield_choice [--workers 2] [--out results/shield-choice.csv]

Every (cooperative pairs or not, braking fraction, decay) of a small grid (D_s 0.05 m), with `direct`, EPF and FEPF1, on the GA's
training worlds (`worlds/training-set/`, the first of each layout in
`worlds/clutter-training/`, routed): contacts, infeasible steps, interventions, UAVs
home, and the total path and makespan over the same controller's flight without the
filter. The suite, the protocols and the sweep (what the filter is judged on) are never
flown here. The shipped defaults (fepf_pymunk/shield.py) are the cheapest setting
without a contact; docs/safety.md has the table.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = [(coop, brake, decay) for coop in (False, True) for brake in (0.7, 0.9) for decay in (0.25, 0.5, 1.0)]
CONTROLLERS = ("direct", "epf", "fepf1")
COLUMNS = ("cooperative", "braking_fraction", "decay", "controller", "flights", "contacts", "infeasible", "interventions", "arrived",
           "uavs", "path_ratio", "makespan_ratio")


def training_worlds() -> list[Path]:
    clutter = sorted((ROOT / "worlds" / "clutter-training").glob("*.toml"))
    first_of_layout: dict[str, Path] = {}
    for p in clutter:
        first_of_layout.setdefault(p.stem.split("-")[0], p)
    return sorted((ROOT / "worlds" / "training-set").glob("*.toml"))[:12] + list(first_of_layout.values())


def fly_one(task: tuple) -> dict:
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.metrics import summarize
    from fepf_pymunk.shield import ShieldParams, Shielded
    from fepf_pymunk.simulation import fly
    from fepf_pymunk.world import load_world
    path, controller, setting = task
    world = load_world(path)
    c = make_controller(controller, world)
    if setting is not None:
        coop, brake, decay = setting
        c = Shielded(c, ShieldParams(cooperative=coop, braking_fraction=brake, decay=decay))
    s = summarize(fly(world, c, seed=0))
    return {**s, "world": str(path), "controller": controller, "setting": setting}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, help="also write the table as CSV")
    args = ap.parse_args(argv)
    from fepf_pymunk import atomic
    from fepf_pymunk.executors import make_map
    worlds = training_worlds()
    tasks: list[tuple[str, str, tuple[bool, float, float] | None]] = [
        (str(w), c, None) for w in worlds for c in CONTROLLERS]
    tasks += [(str(w), c, k) for k in SETTINGS for w in worlds for c in CONTROLLERS]
    mapper = make_map(args.workers)
    try:
        results = mapper(fly_one, tasks)
    finally:
        mapper.close()
    bare = {(r["world"], r["controller"]): r for r in results if r["setting"] is None}
    rows = []
    for k in SETTINGS:
        for c in CONTROLLERS:
            rs = [r for r in results if r["setting"] == k and r["controller"] == c]
            both = [(r, bare[(r["world"], c)]) for r in rs if r["all_arrived"] and bare[(r["world"], c)]["all_arrived"]]
            path = sum(r["total_path_length_m"] for r, _ in both) / max(sum(b["total_path_length_m"] for _, b in both), 1e-9)
            span = sum(r["makespan_s"] for r, _ in both) / max(sum(b["makespan_s"] for _, b in both), 1e-9)
            rows.append({"cooperative": k[0], "braking_fraction": k[1], "decay": k[2], "controller": c,
                         "flights": len(rs),
                         "contacts": sum(r["contacts"] for r in rs),
                         "infeasible": sum(r["shield_infeasible"] for r in rs),
                         "interventions": sum(r["shield_interventions"] for r in rs),
                         "arrived": sum(r["arrived"] for r in rs), "uavs": sum(len(r["uavs"]) for r in rs),
                         "path_ratio": round(path, 5) if both else math.nan,
                         "makespan_ratio": round(span, 5) if both else math.nan})
    for c in CONTROLLERS:
        rs = [b for (w, cc), b in bare.items() if cc == c]
        print(f"without the filter, {c}: {sum(r['contacts'] for r in rs)} contacts, "
              f"{sum(r['arrived'] for r in rs)}/{sum(len(r['uavs']) for r in rs)} home on {len(rs)} worlds")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    sys.stdout.write(buf.getvalue())
    if args.out:
        atomic.write_text(args.out, buf.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
