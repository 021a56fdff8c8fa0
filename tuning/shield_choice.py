"""The safety filter's parameters chosen by measurement, on training worlds only.

    python -m tuning.shield_choice [--workers 2] [--out results/shield-choice.csv]
    python -m tuning.shield_choice --air [--workers 2] [--out results/shield-air-choice.csv]

Every (cooperative pairs or not, braking fraction, decay) of a small grid (D_s 0.05 m), with
`direct`, EPF and FEPF1, on the GA's
training worlds (`worlds/training-set/`, the first of each layout in
`worlds/clutter-training/`, routed): contacts, infeasible steps, interventions, UAVs
home, and the total path and makespan over the same controller's flight without the
filter. The suite, the protocols and the sweep (what the filter is judged on) are never
flown here. The shipped defaults (fepf_pymunk/simulation/shield.py) are the cheapest setting
without a contact; docs/safety.md has the table.

``--air``: the same worlds at the sweep's moderate, severe and extreme levels, each (air
counted as measured or by its worst case, braking floor, position sigmas) of AIR_SETTINGS.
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
CONTROLLERS = ("direct", "epf-paper", "fepf1-nocrowd")   # as chosen (before the crowd rules)
AIR_LEVELS = ("moderate", "severe", "extreme")
AIR_SETTINGS = [("bound", 0.1, 1.0), ("bound", 0.35, 1.0), ("measured", 0.1, 0.0), ("measured", 0.1, 1.0),
                ("measured", 0.1, 2.0), ("measured", 0.35, 1.0), ("measured", 0.7, 1.0)]
AIR_COLUMNS = ("level", "air", "braking_floor", "position_sigmas", "controller", "flights", "contacts",
               "contact_flights", "infeasible", "arrived", "uavs", "all_home", "path_ratio", "makespan_ratio")
COLUMNS = ("cooperative", "braking_fraction", "decay", "controller", "flights", "contacts", "infeasible",
           "interventions", "arrived", "uavs", "path_ratio", "makespan_ratio")


def training_worlds() -> list[Path]:
    clutter = sorted((ROOT / "worlds" / "clutter-training").glob("*.toml"))
    first_of_layout: dict[str, Path] = {}
    for p in clutter:
        first_of_layout.setdefault(p.stem.split("-")[0], p)
    return sorted((ROOT / "worlds" / "training-set").glob("*.toml"))[:12] + list(first_of_layout.values())


def fly_one(task: tuple) -> dict:
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.evaluation.metrics import summarize
    from fepf_pymunk.simulation.flight import fly
    from fepf_pymunk.simulation.shield import Shielded, ShieldParams
    from fepf_pymunk.world.disturbance import LEVELS
    from fepf_pymunk.world.spec import load_world
    path, controller, setting, level = task
    world = load_world(path)
    c = make_controller(controller, world)
    if setting is not None and level is None:
        coop, brake, decay = setting
        c = Shielded(c, ShieldParams(cooperative=coop, braking_fraction=brake, decay=decay))
    elif setting is not None:
        air, floor, sigmas = setting
        c = Shielded(c, ShieldParams(air_push=air, braking_floor=floor, position_sigmas=sigmas))
    s = summarize(fly(world, c, seed=0, disturbance=None if level is None else LEVELS[level]))
    return {**s, "world": str(path), "controller": controller, "setting": setting, "level": level}


def _ratios(pairs: list[tuple[dict, dict]]) -> tuple[float, float]:
    """Total path and makespan over the bare flights', on the worlds where both got every UAV home."""
    both = [(r, b) for r, b in pairs if r["all_arrived"] and b["all_arrived"]]
    if not both:
        return math.nan, math.nan
    path = sum(r["total_path_length_m"] for r, _ in both) / max(sum(b["total_path_length_m"] for _, b in both), 1e-9)
    span = sum(r["makespan_s"] for r, _ in both) / max(sum(b["makespan_s"] for _, b in both), 1e-9)
    return round(path, 5), round(span, 5)


def air_rows(results: list[dict]) -> list[dict]:
    bare = {(r["world"], r["controller"], r["level"]): r for r in results if r["setting"] is None}
    rows = []
    for level in AIR_LEVELS:
        for k in AIR_SETTINGS:
            for c in CONTROLLERS:
                rs = [r for r in results if r["setting"] == k and r["controller"] == c and r["level"] == level]
                path, span = _ratios([(r, bare[(r["world"], c, level)]) for r in rs])
                rows.append({"level": level, "air": k[0], "braking_floor": k[1], "position_sigmas": k[2],
                             "controller": c, "flights": len(rs), "contacts": sum(r["contacts"] for r in rs),
                             "contact_flights": sum(r["contacts"] > 0 for r in rs),
                             "infeasible": sum(r["shield_infeasible"] for r in rs),
                             "arrived": sum(r["arrived"] for r in rs), "uavs": sum(len(r["uavs"]) for r in rs),
                             "all_home": sum(bool(r["all_arrived"]) for r in rs),
                             "path_ratio": path, "makespan_ratio": span})
        for c in CONTROLLERS:
            rs = [b for (w, cc, lv), b in bare.items() if cc == c and lv == level]
            print(f"{level}, without the filter, {c}: {sum(r['contacts'] for r in rs)} contacts in "
                  f"{sum(r['contacts'] > 0 for r in rs)} flights, {sum(r['arrived'] for r in rs)}/"
                  f"{sum(len(r['uavs']) for r in rs)} home, every UAV in {sum(bool(r['all_arrived']) for r in rs)}")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, help="also write the table as CSV")
    ap.add_argument("--air", action="store_true", help="the air's settings at the windy levels (AIR_SETTINGS)")
    args = ap.parse_args(argv)
    from fepf_pymunk.util.executors import make_map
    worlds = training_worlds()
    if args.air:
        tasks: list[tuple] = [(str(w), c, k, lv) for lv in AIR_LEVELS for k in [None, *AIR_SETTINGS]
                              for w in worlds for c in CONTROLLERS]
    else:
        tasks = [(str(w), c, None, None) for w in worlds for c in CONTROLLERS]
        tasks += [(str(w), c, k, None) for k in SETTINGS for w in worlds for c in CONTROLLERS]
    mapper = make_map(args.workers)
    try:
        results = mapper(fly_one, tasks)
    finally:
        mapper.close()
    if args.air:
        return _write(air_rows(results), AIR_COLUMNS, args.out)
    bare = {(r["world"], r["controller"]): r for r in results if r["setting"] is None}
    rows = []
    for k in SETTINGS:
        for c in CONTROLLERS:
            rs = [r for r in results if r["setting"] == k and r["controller"] == c]
            path, span = _ratios([(r, bare[(r["world"], c)]) for r in rs])
            rows.append({"cooperative": k[0], "braking_fraction": k[1], "decay": k[2], "controller": c,
                         "flights": len(rs),
                         "contacts": sum(r["contacts"] for r in rs),
                         "infeasible": sum(r["shield_infeasible"] for r in rs),
                         "interventions": sum(r["shield_interventions"] for r in rs),
                         "arrived": sum(r["arrived"] for r in rs), "uavs": sum(len(r["uavs"]) for r in rs),
                         "path_ratio": path, "makespan_ratio": span})
    for c in CONTROLLERS:
        rs = [b for (w, cc), b in bare.items() if cc == c]
        print(f"without the filter, {c}: {sum(r['contacts'] for r in rs)} contacts, "
              f"{sum(r['arrived'] for r in rs)}/{sum(len(r['uavs']) for r in rs)} home on {len(rs)} worlds")
    return _write(rows, COLUMNS, args.out)


def _write(rows: list[dict], columns: tuple[str, ...], out: Path | None) -> int:
    from fepf_pymunk.util import atomic
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    sys.stdout.write(buf.getvalue())
    if out:
        atomic.write_text(out, buf.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
