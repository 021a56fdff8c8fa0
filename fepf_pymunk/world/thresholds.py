"""Safety thresholds from the uncertainties of Sec. 3.1.2 (Eqs. 8-9), never typed in."""

from __future__ import annotations

from dataclasses import dataclass

MAX_UAV_RADIUS_M = 0.6           # [m] the paper's largest UAV
# What distance a threshold bounds (docs/safety.md, "The threshold's distance"):
# "centre": a UAV's centre to another UAV's centre, or to an obstacle's surface -- the
#   scale of Eq. (8), which inflates 2 x the largest radius, the centre distance at which
#   two UAVs touch (the paper: "the physical collision occurs at 1.2 m");
# "surface": the gap between the UAV's disc and the other disc or obstacle (the reading
#   used before 2026-12-16, stricter by the radii).
THRESHOLD_READINGS = ("centre", "surface")
THRESHOLD_READING = "centre"
MODELLING_UNCERTAINTY = 2.0 / 3.0  # in (0, 1]
ENVIRONMENTAL_UNCERTAINTY = 1.0    # in (0, 1]


@dataclass(frozen=True)
class Uncertainty:
    max_radius_m: float = MAX_UAV_RADIUS_M
    modelling: float = MODELLING_UNCERTAINTY
    environmental: float = ENVIRONMENTAL_UNCERTAINTY

    def __post_init__(self):
        if not self.max_radius_m > 0:
            raise ValueError("max_radius_m must be > 0")
        for name in ("modelling", "environmental"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} uncertainty must be in (0, 1]")

    @property
    def tau1(self) -> float:
        """Eq. (8): tau1 = 2 * max radius * (1 + modelling uncertainty) [m]."""
        return 2.0 * self.max_radius_m * (1.0 + self.modelling)

    @property
    def tau2(self) -> float:
        """Eq. (9): tau2 = tau1 * (1 + environmental uncertainty) [m]."""
        return self.tau1 * (1.0 + self.environmental)

    def resolve(self, threshold: str | float) -> float:
        """'tau1', 'tau2' or a number of metres -> metres."""
        if isinstance(threshold, str):
            if threshold == "tau1":
                return self.tau1
            if threshold == "tau2":
                return self.tau2
            raise ValueError(f"threshold must be tau1, tau2 or metres, got {threshold!r}")
        if not threshold > 0:
            raise ValueError(f"threshold must be > 0 m, got {threshold}")
        return float(threshold)
