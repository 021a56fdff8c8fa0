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
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from fepf_pymunk.util import atomic
from fepf_pymunk.util.errors import InputError
from fepf_pymunk.world.generator import generate
from fepf_pymunk.util.progress import Progress
from fepf_pymunk.world.spec import load_world, parse_world
from fepf_pymunk.world.writing import format_world

@dataclass(frozen=True)
class Protocol:
    """A comparison: who flies, how many UAVs, how many cases of each, the generator seed."""

    controllers: tuple[str, ...]
    uavs: tuple[int, ...]
    cases: int
    seed: int


PAPER = Protocol(controllers=("epf", "fepf1", "fepf2"), uavs=(4, 6, 8, 10, 12, 14), cases=100, seed=0)
OBSTACLES_PER_CASE = 6
# the metrics (metrics.METRICS, by name) each row carries, between the case's identity and its wall time
CSV_METRICS = ("total_path_length_m", "min_separation_m", "contacts", "threshold_violations", "all_arrived", "arrived",
               "makespan_s", "flowtime_s", "sim_time_s")
COLUMNS = ("controller", "uavs", "case", "seed", *CSV_METRICS, "wall_seconds")
CSV_NAME = "cases.csv"
BATCH_FLIGHTS = 64  # flights between CSV checkpoints: the workers wait for a batch's slowest flight


def case_seed(seed: int, uavs: int, case: int) -> int:
    """Each case's generator seed: distinct for every (seed, UAV count, case)."""
    return seed * 1_000_000 + uavs * 1_000 + case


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


def fly_case(task: tuple) -> dict:
    """One controller on one case file -> one CSV row (runs in a worker)."""
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.evaluation.metrics import shield_columns, summarize
    from fepf_pymunk.simulation.flight import fly
    controller, uavs, case, seed, path = task
    world = load_world(path)
    t0 = time.perf_counter()
    s = summarize(fly(world, make_controller(controller, world), seed=seed))
    return {"controller": controller, "uavs": uavs, "case": case, "seed": case_seed(seed, uavs, case),
            **{name: s[name] for name in CSV_METRICS + shield_columns([controller])},
            "wall_seconds": round(time.perf_counter() - t0, 3)}


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    from fepf_pymunk.evaluation.metrics import SHIELD_METRICS, parse_cell
    for r in rows:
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
    out = Path(out)
    write_cases(out, uavs, cases, seed)
    path = out / CSV_NAME

    def chosen(r: dict) -> bool:
        return r["controller"] in controllers and r["uavs"] in uavs and r["case"] < cases
    earlier = read_rows(path)
    rows = [r for r in earlier if chosen(r)]
    kept = [r for r in earlier if not chosen(r)]   # another selection's flights stay in the CSV
    done = {(r["controller"], r["uavs"], r["case"]) for r in rows}
    tasks = [(c, n, k, seed, str(case_path(out, n, k))) for n in uavs for k in range(cases) for c in controllers
             if (c, n, k) not in done]
    bar = Progress(len(tasks), "compare", enabled=progress)
    for start in range(0, len(tasks), batch):
        rows += mapper(fly_case, tasks[start:start + batch])
        write_rows(path, kept + rows)
        bar.update(min(start + batch, len(tasks)))
    bar.close()
    write_rows(path, kept + rows)
    return [r for r in read_rows(path) if chosen(r)]
