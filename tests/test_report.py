"""The comparison report's statistics, recomputed here from the CSV it was made from."""

import csv
import io
import re

import numpy as np
from scipy.stats import wilcoxon

from fepf_pymunk.evaluation.compare import COLUMNS, read_rows, write_rows
from fepf_pymunk.evaluation.report import finished_by_all, pair_statistics, write_report


def _rows(tmp_path):
    """A hand-made CSV: 3 controllers x 2 UAV counts x 12 cases; epf leaves a UAV out in one case."""
    rng = np.random.default_rng(7)
    rows = []
    for n in (4, 8):
        for case in range(12):
            base = 300.0 * n + rng.normal(0, 10)
            for c, scale in (("epf", 1.0), ("fepf1", 0.99), ("fepf2", 1.004)):
                arrived = not (c == "epf" and n == 8 and case == 3)
                rows.append({"controller": c, "uavs": n, "case": case, "seed": case, "contacts": 0,
                             "total_path_length_m": round(base * scale * (1 + rng.normal(0, 0.002)), 3),
                             "min_separation_m": 2.5, "threshold_violations": 0, "all_arrived": arrived,
                             "arrived": n if arrived else n - 1,
                             "makespan_s": round(40.0 * scale + rng.normal(0, 1), 3) if arrived else None,
                             "flowtime_s": 100.0, "sim_time_s": 50.0, "wall_seconds": 0.1})
    write_rows(tmp_path / "cases.csv", rows)
    return read_rows(tmp_path / "cases.csv")


def test_pair_statistics_recomputed_from_the_csv(tmp_path):
    rows = _rows(tmp_path)
    controllers = ["epf", "fepf1", "fepf2"]
    finished = finished_by_all(rows, controllers)
    assert len(finished) == 23 and (8, 3) not in finished  # epf's unfinished case leaves out every controller
    with open(tmp_path / "cases.csv", newline="") as f:
        raw = list(csv.DictReader(f))
    assert tuple(raw[0]) == COLUMNS
    for metric in ("total_path_length_m", "makespan_s"):
        for a, b in (("fepf1", "epf"), ("fepf2", "epf"), ("fepf1", "fepf2")):
            for n in (4, 8, None):
                keys = sorted(k for k in finished if n is None or k[0] == n)
                val = {(r["controller"], int(r["uavs"]), int(r["case"])): float(r[metric]) for r in raw
                       if r[metric] not in ("", "None")}
                x = np.array([val[(a, *k)] for k in keys])
                y = np.array([val[(b, *k)] for k in keys])
                st = pair_statistics(rows, a, b, metric, finished, n)
                assert st["n"] == len(keys)
                assert np.isclose(st["mean_ratio"], np.mean(x / y)) and np.isclose(st["median_ratio"], np.median(x / y))
                assert st["a_smaller"] == int((x < y).sum()) and st["b_smaller"] == int((x > y).sum())
                assert np.isclose(st["p_value"], wilcoxon(x, y).pvalue)
    text = write_report(rows, controllers, tmp_path)
    line = next(line for line in text.splitlines() if line.startswith("| fepf1/epf | all |"))
    st = pair_statistics(rows, "fepf1", "epf", "total_path_length_m", finished)
    assert f"| {st['n']} | {st['mean_ratio']:.5f} | {st['median_ratio']:.5f} |" in line
    assert re.search(rf"\| {st['p_value']:.3g} \|$", line)
    # Table VI's means: over the cases every controller finished
    row8 = next(line for line in text.splitlines() if line.startswith("| 8 | 11 |"))
    mean_epf8 = np.mean([r["total_path_length_m"] for r in rows if r["controller"] == "epf" and r["uavs"] == 8
                         and (8, r["case"]) in finished])
    assert f"| {mean_epf8:.2f} |" in row8


def test_report_reads_a_csv_from_before_the_time_columns(tmp_path):
    rows = _rows(tmp_path)
    buf = io.StringIO()
    old = [c for c in COLUMNS if c not in ("arrived", "makespan_s", "flowtime_s")]
    w = csv.DictWriter(buf, fieldnames=old, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    (tmp_path / "cases.csv").write_text(buf.getvalue())
    old_rows = read_rows(tmp_path / "cases.csv")
    assert old_rows[0]["makespan_s"] is None
    assert "## Paired statistics" in write_report(old_rows, ["epf", "fepf1"], tmp_path)


def test_the_ratios_are_against_the_papers_epf_when_it_flew_and_the_protocol_flies_it():
    """epf and fepf1 fly the crowd rules now: the paper's protocol flies epf-paper (Algorithm 1
    as the paper reads it) and fepf1-nocrowd and the path ratios are against it whenever it flew, else against epf."""
    from fepf_pymunk.evaluation.compare import PAPER
    from fepf_pymunk.evaluation.report import reference_of
    assert PAPER.controllers == ("epf-paper", "fepf1-nocrowd", "fepf2")   # the paper's readings
    assert reference_of(["fepf1", "epf", "epf-paper"]) == "epf-paper"
    assert reference_of(["fepf1", "epf"]) == "epf"
    assert reference_of(["fepf1"]) == "epf"
