"""The statistical comparison of Sec. 4.1.2: many random cases, several controllers, one CSV.

    python -m fepf_pymunk compare --controllers epf,fepf1,fepf2 --uavs 4,6,8,10,12,14 --cases 100 \\
        --seed 0 --workers 2 --out results/NAME/
    python -m fepf_pymunk compare --paper --out results/paper/     # exactly the paper's 600 cases

Every controller flies the same case files (written once to OUT/cases/). Flights go
through the GA's pluggable map (worker processes or Dask). The CSV is rewritten
atomically after every batch, so an interrupted comparison resumes without flying
finished (controller, case) pairs again.
"""

from __future__ import annotations

import csv
import tomllib
from dataclasses import dataclass
from pathlib import Path

from fepf_pymunk.evaluation.campaign import BATCH_FLIGHTS, CSV_METRICS, Case, case_seed, run_campaign
from fepf_pymunk.util import atomic
from fepf_pymunk.util.errors import InputError
from fepf_pymunk.world.generator import generate
from fepf_pymunk.world.spec import parse_world
from fepf_pymunk.world.writing import format_world


@dataclass(frozen=True)
class Protocol:
    """A comparison: who flies, how many UAVs, how many cases of each, the generator seed."""

    controllers: tuple[str, ...]
    uavs: tuple[int, ...]
    cases: int
    seed: int


PAPER = Protocol(controllers=("epf-paper", "fepf1-nocrowd", "fepf2"), uavs=(4, 6, 8, 10, 12, 14), cases=100, seed=0)
OBSTACLES_PER_CASE = 6
COLUMNS = ("controller", "uavs", "case", "seed", *CSV_METRICS, "wall_seconds")
CSV_NAME = "cases.csv"
TEXT_COLUMNS = ("controller", "level")   # cases.csv's and robustness.csv's text


def case_path(out: Path, uavs: int, case: int) -> Path:
    return out / "cases" / f"uav{uavs:02d}-case{case:03d}.toml"


def write_cases(out: Path, uavs: list[int], cases: int, seed: int) -> None:
    """Write every case file once; an existing one must be exactly what the seed gives."""
    for n in uavs:
        for c in range(cases):
            s = case_seed(seed, n, c)
            world = generate(n, s, OBSTACLES_PER_CASE, name=f"uav{n:02d}-case{c:03d}")
            text = format_world(world, f"Comparison case: python -m fepf_pymunk generate --uavs {n} --seed {s} "
                                       f"--obstacles {OBSTACLES_PER_CASE}")
            path = case_path(out, n, c)
            if path.exists():
                if path.read_text() != text:
                    raise InputError(str(path), "case", "differs from what --seed gives: another comparison's "
                                                        "folder? use a new --out")
                continue
            parse_world(tomllib.loads(text), str(path))
            atomic.write_text(path, text)


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    from fepf_pymunk.evaluation.metrics import SHIELD_METRICS, parse_cell
    from fepf_pymunk.util.text import csv_text
    for r in rows:
        for name in TEXT_COLUMNS:   # a name the writer kept from reading as a formula, back as it was
            if r.get(name) is not None:
                r[name] = csv_text(r[name])
        r["uavs"], r["case"], r["seed"] = int(r["uavs"]), int(r["case"]), int(r["seed"])
        for name in CSV_METRICS:
            r[name] = parse_cell(name, r[name]) if name in r else None  # None: a CSV from before the column
        for name in SHIELD_METRICS:
            if r.get(name) not in (None, ""):
                r[name] = parse_cell(name, r[name])
            else:
                r.pop(name, None)
        r["wall_seconds"] = float(r["wall_seconds"]) if r.get("wall_seconds") not in (None, "", "None") else None
    return rows


def write_rows(path: Path, rows: list[dict]) -> None:
    """The CSV in case order, controllers in their first-seen order within a case."""
    from fepf_pymunk.evaluation.metrics import with_shield_columns
    order: dict[str, int] = {}
    atomic.write_csv(path, sorted(rows, key=lambda r: (r["uavs"], r["case"],
                                                       order.setdefault(r["controller"], len(order)))),
                     with_shield_columns(COLUMNS, [r["controller"] for r in rows]))


def run_compare(controllers: list[str], uavs: list[int], cases: int, seed: int, out: Path, mapper,
                progress: bool = True, batch: int = BATCH_FLIGHTS) -> list[dict]:
    """Every controller on every case (written once into DIR/cases/), resumable, into
    DIR/cases.csv (``campaign.run_campaign``)."""
    out = Path(out)
    write_cases(out, uavs, cases, seed)
    tasks = [Case(c, n, k, seed, str(case_path(out, n, k))) for n in uavs for k in range(cases) for c in controllers]
    return run_campaign(out / CSV_NAME, tasks, key=lambda r: (r["controller"], r["uavs"], r["case"]),
                        task_key=lambda t: (t.controller, t.uavs, t.case),
                        chosen=lambda r: r["controller"] in controllers and r["uavs"] in uavs and r["case"] < cases,
                        read_rows=read_rows, write_rows=write_rows, mapper=mapper, label="compare",
                        progress=progress, batch=batch)
