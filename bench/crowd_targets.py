"""Issue 31's targets, read off a crowd evaluation (``compare --worlds worlds/crowd``'s folder).

    python -m fepf_pymunk compare --worlds worlds/crowd --routes auto \\
        --controllers orca,epf-paper,epf,epf+shield,fepf1-nocrowd,fepf1-nocrowd+shield,fepf1-crowd,fepf1-crowd+shield \\
        --out DIR
    python bench/crowd_targets.py DIR [--fepf fepf1-crowd] [--epf epf]

Prints every target with its figure and whether it is met, from DIR/flights.csv and
DIR/worlds.csv (the lower bounds): UAVs home and deadlocks at the end per controller;
contacts with the filter; the FEPF's contacts alone against EPF's; makespan against
ORCA's on the open crowds and against twice the bound everywhere; path over its bound;
the flow through doorways and bottlenecks over their capacity.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

OPEN = ("antipodal", "crossing", "dense")
DOORS = ("doorway", "bottleneck")


def _read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _num(v: str) -> float | None:
    return None if v in ("", "None", "nan") else float(v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--fepf", default="fepf1-crowd", help="the FEPF judged (default fepf1-crowd)")
    ap.add_argument("--epf", default="epf", help="the EPF it is held against (default epf)")
    args = ap.parse_args(argv)
    flights = _read(args.results / "flights.csv")
    bounds = {b["world"]: b for b in _read(args.results / "worlds.csv")}
    by = {(r["world"], r["controller"]): r for r in flights}
    worlds = sorted({r["world"] for r in flights})
    kind = {w: by_w["layout"] for (w, _), by_w in by.items()}
    f, fs, e, es = args.fepf, args.fepf + "+shield", args.epf, args.epf + "+shield"
    lines = []

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    for c in (f, fs, es, "orca"):
        rs = [by[(w, c)] for w in worlds if (w, c) in by]
        home, uavs = sum(int(r["arrived"]) for r in rs), sum(int(r["uavs"]) for r in rs)
        full = sum(r["all_arrived"] == "True" for r in rs)
        dl = sum(int(r["deadlocks_at_end"] or 0) for r in rs)
        lines.append(f"every UAV home, no deadlock at the end: {c}: {home}/{uavs} home, {full}/{len(rs)} worlds all "
                     f"home, {dl} deadlocks at the end -> {verdict(home == uavs and dl == 0)}")
    for c in (fs, es):
        rs = [by[(w, c)] for w in worlds if (w, c) in by]
        n = sum(int(r["contacts"]) for r in rs)
        bad = [r["world"] for r in rs if int(r["contacts"])]
        lines.append(f"no contact with the filter: {c}: {n} contacts in {len(bad)} worlds {bad[:6]} -> "
                     f"{verdict(n == 0)}")
    cf = sum(int(by[(w, f)]["contacts"]) for w in worlds if (w, f) in by)
    ce = sum(int(by[(w, e)]["contacts"]) for w in worlds if (w, e) in by)
    lines.append(f"{f} alone no more contacts than {e}: {cf} against {ce} -> {verdict(cf <= ce)}")
    for c in (fs, f, es):
        worse, compared, over2, path = [], 0, [], []
        for w in worlds:
            r, o = by.get((w, c)), by.get((w, "orca"))
            if r is None or r["all_arrived"] != "True":
                continue
            span, lb = _num(r["makespan_s"]), _num(bounds[w]["lb_makespan_s"])
            if span is None or lb is None:
                continue
            if span > 2 * lb:
                over2.append(f"{w} {span / lb:.2f}")
            plb = _num(bounds[w]["lb_path_m"])
            if plb:
                path.append((float(r["total_path_length_m"]) / plb, w))
            if kind[w] in OPEN and o is not None:
                compared += 1
                ospan = _num(o["makespan_s"]) if o["all_arrived"] == "True" else None
                if ospan is not None and span > ospan:
                    worse.append(f"{w} {span:.1f}>{ospan:.1f}")
        lines.append(f"makespan at most ORCA's on the open crowds: {c}: longer in {len(worse)} of {compared} "
                     f"{worse[:6]} -> {verdict(not worse)}")
        lines.append(f"makespan at most 2x the bound: {c}: over in {len(over2)} worlds {over2[:8]} -> "
                     f"{verdict(not over2)}")
        worst = max(path) if path else (float('nan'), '-')
        lines.append(f"path at most 1.25x the bound: {c}: worst {worst[0]:.3f} ({worst[1]}), "
                     f"{sum(p > 1.25 for p, _ in path)} of {len(path)} over -> "
                     f"{verdict(all(p <= 1.25 for p, _ in path))}")
    for c in (fs, f, es, "orca"):
        shares = [(_num(by[(w, c)]["passage_flow_share"]), w) for w in worlds
                  if kind[w] in DOORS and (w, c) in by]
        low = [f"{w} {s:.2f}" for s, w in shares if s is None or s < 0.5]
        mean = [s for s, _ in shares if s is not None]
        lines.append(f"flow at least half the capacity at doorways and bottlenecks: {c}: mean "
                     f"{sum(mean) / max(len(mean), 1):.3f}, below half in {len(low)} of {len(shares)} {low[:6]} -> "
                     f"{verdict(not low)}")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
