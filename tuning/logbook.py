"""The GA's per-generation logbook: CSV and a convergence plot."""

from __future__ import annotations

import csv
import io

from fepf_pymunk import atomic

COLUMNS = ("generation", "best", "mean", "worst", "evaluations", "seconds")


def write_csv(rows: list[dict], path) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(row[k]) if isinstance(row[k], float) else row[k]) for k in COLUMNS})
    atomic.write_text(path, buf.getvalue())


def read_csv(path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: (int(v) if k in ("generation", "evaluations") else float(v)) for k, v in row.items()}
                for row in csv.DictReader(f)]


def plot_convergence(rows: list[dict], path, title: str) -> None:
    from fepf_pymunk.plots import plt, save  # Agg backend
    gens = [r["generation"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    ax.plot(gens, [r["best"] for r in rows], label="best", lw=2)
    ax.plot(gens, [r["mean"] for r in rows], label="mean", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness F, Eq. (10) [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title)
    save(fig, path)
