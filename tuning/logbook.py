"""The GA's per-generation logbook: CSV and a convergence plot."""

from __future__ import annotations

import csv
import io

from fepf_pymunk.util import atomic

COLUMNS = ("generation", "best", "mean", "worst", "evaluations", "seconds")
# the generation's best genome, on the training worlds (best_*) and the validation worlds (val_*)
SCORE_COLUMNS = ("path_length", "time_loss", "makespan", "flowtime", "uav_contacts", "obstacle_contacts",
                 "threshold_violations", "not_arrived")
INT_COLUMNS = {"generation", "evaluations"} | {f"{p}_{k}" for p in ("best", "val") for k in SCORE_COLUMNS
                                                if k.endswith(("contacts", "violations", "arrived"))}


def write_csv(rows: list[dict], path) -> None:
    """The logbook; the columns of the best and validation scores appear when rows have them."""
    extra = [f"best_{k}" for k in SCORE_COLUMNS] if any("best_path_length" in r for r in rows) else []
    extra += [f"val_{k}" for k in ("fitness", *SCORE_COLUMNS)] if any("val_fitness" in r for r in rows) else []
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS + tuple(extra), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(row.get(k)) if isinstance(row.get(k), float) else row.get(k))
                         for k in COLUMNS + tuple(extra)})
    atomic.write_text(path, buf.getvalue())


def plot_convergence(rows: list[dict], path, title: str) -> None:
    from fepf_pymunk.render.plots import figure, save
    gens = [r["generation"] for r in rows]
    fig, ax = figure(figsize=(7, 4))
    ax.plot(gens, [r["best"] for r in rows], label="best", lw=2)
    ax.plot(gens, [r["mean"] for r in rows], label="mean", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness F, Eq. (10) [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title)
    save(fig, path)
