"""Figures drawn with matplotlib's Agg backend (no display): membership functions for now."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fepf_pymunk import atomic  # noqa: E402
from fepf_pymunk.fuzzy import Partition  # noqa: E402
from fepf_pymunk.genome import attractive_fis, repulsive_fis  # noqa: E402

X_LABELS = {"GOALDIST": "GOALDIST [m]", "VELDIFF": "VELDIFF [m/s]", "m_a": "attractive magnitude m_a",
            "OBSDIST": "OBSDIST [m]", "ANGDIFF": "ANGDIFF [deg]", "m_r": "repulsive magnitude m_r"}
COLOURS = ("tab:blue", "tab:orange", "tab:green")


def _draw_partition(ax, p: Partition, x_max: float | None = None) -> None:
    hi = p.hi if x_max is None else min(p.hi, x_max)
    x = np.union1d(np.linspace(p.lo, hi, 800), p.corners().ravel()[p.corners().ravel() <= hi])
    m = p.memberships(x)
    scale = 180.0 / math.pi if p.name == "ANGDIFF" else 1.0
    for k in range(3):
        ax.plot(x * scale, m[:, k], color=COLOURS[k], lw=2, label=p.labels[k])
    for v in sorted(set(np.round(p.corners().ravel(), 9))):
        if p.lo < v <= hi:
            ax.axvline(v * scale, color="0.85", lw=0.8, zorder=0)
    ax.set_xlim(p.lo * scale, hi * scale)
    ax.set_ylim(-0.03, 1.08)
    ax.set_xlabel(X_LABELS.get(p.name, p.name))
    ax.set_ylabel("membership")
    ax.legend(loc="center right", fontsize=8, framealpha=0.9)


def plot_memberships(genome, path, title: str = "FEPF membership functions") -> None:
    """The figure the paper's Fig. 3 would be: all six variables of both systems."""
    fis1, fis2 = attractive_fis(genome), repulsive_fis(genome)
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), constrained_layout=True)
    goal, vel = fis1.inputs
    dist, ang = fis2.inputs
    # distances are shown to a little past the last corner: the rest of the universe is flat
    _draw_partition(axes[0, 0], goal, x_max=goal.c * 1.4)
    _draw_partition(axes[0, 1], vel, x_max=max(vel.c * 1.4, 10.0))
    _draw_partition(axes[0, 2], fis1.output)
    _draw_partition(axes[1, 0], dist, x_max=dist.c * 1.4)
    _draw_partition(axes[1, 1], ang)
    _draw_partition(axes[1, 2], fis2.output)
    axes[0, 0].set_title("FIS-1 (attractive): inputs and output", loc="left")
    axes[1, 0].set_title("FIS-2 (repulsive): inputs and output", loc="left")
    fig.suptitle(title)
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
