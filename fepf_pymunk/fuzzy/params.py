"""FEPF parameter files: the genome, the safety threshold and where they came from.

```toml
[fepf]
genome = [2.0, 8.0, ...]     # the 25 genes P(1)..P(25) of Table III
threshold = "tau1"           # "tau1", "tau2" or metres; the safety threshold tau
repulsive_max = 4.0          # optional: FIS-2's output universe top (default 1.5, the paper design)
monotone_rules = true        # optional: Table II is monotone (checked; default false)
goal_fade = true             # optional: obstacles farther than the goal push less (default false)

[uncertainty]                # optional: the inputs of Eqs. (8)-(9)
max_radius_m = 0.6
modelling = 0.6666666666666666
environmental = 1.0

[provenance]                 # free-form record of how the file was made
method = "hand-set"
```
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fepf_pymunk.fuzzy.genome import (
    COOPERATIONS,
    REPULSIVE_MAX,
    Design,
    GenomeError,
    check_genome,
    close_floor,
    is_monotone,
)
from fepf_pymunk.util.errors import InputError
from fepf_pymunk.util.schema import Table, check_number, read_toml
from fepf_pymunk.world.thresholds import Uncertainty

HANDSET_PARAMS = Path(__file__).resolve().parents[1] / "data" / "fepf-default.toml"   # the hand-set genome
TUNED_DIR = Path(__file__).resolve().parents[2] / "tuning" / "results"   # the GA's shipped files
# fepf1 is FEPF1's genome with the crowd rules (docs/crowds.md, "FEPF1 with the crowd rules is the default"),
# 2026-12-25; fepf1-nocrowd the same genome as the paper reads another UAV (the default before)
SHIPPED = {"fepf1": TUNED_DIR / "crowd" / "fepf1.toml", "fepf1-nocrowd": TUNED_DIR / "fepf1.toml",
           "fepf2": TUNED_DIR / "fepf2.toml", "fepf-handset": HANDSET_PARAMS,
           # the models of the paper design (genome.DESIGNS["paper"]), trained on seven worlds, 2026-12-14
           "fepf1-paper": TUNED_DIR / "paper-design" / "fepf1.toml",
           "fepf2-paper": TUNED_DIR / "paper-design" / "fepf2.toml",
           # retrained with cluttered worlds (docs/clutter.md), 2026-12-16: the defaults stay fepf1 / fepf2
           "fepf1-clutter": TUNED_DIR / "clutter" / "fepf1.toml",
           "fepf2-clutter": TUNED_DIR / "clutter" / "fepf2.toml",
           # the shipped genomes with the crowd rules between UAVs, not retrained (docs/crowds.md), 2026-12-25:
           # fepf1-crowd is fepf1 (its name in the crowd figures); fepf2-crowd stays beside fepf2 (docs/crowds.md)
           "fepf1-crowd": TUNED_DIR / "crowd" / "fepf1.toml",
           "fepf2-crowd": TUNED_DIR / "crowd" / "fepf2.toml"}
DEFAULT_PARAMS = SHIPPED["fepf1"]   # plain `fepf` flies FEPF1


@dataclass(frozen=True)
class FepfParams:
    genome: np.ndarray = field(repr=False)
    threshold: str | float            # as written: "tau1", "tau2" or metres
    threshold_m: float                # resolved [m]
    uncertainty: Uncertainty
    provenance: dict
    source: str = "<memory>"
    design: Design = Design()         # how the genome decodes (genome.Design)


def load_params(path: str | Path | None = None) -> FepfParams:
    path = Path(path) if path is not None else DEFAULT_PARAMS
    return parse_params(read_toml(path), str(path))


def _uncertainty(top: Table) -> Uncertainty:
    """[uncertainty] of a parameter file (Eqs. 8-9's inputs), the paper's where absent."""
    unc = Uncertainty()
    if top.has("uncertainty"):
        u = top.table("uncertainty")
        values = dict(max_radius_m=u.number("max_radius_m", unc.max_radius_m, positive=True),
                      modelling=u.number("modelling", unc.modelling, minimum=0.0, maximum=1.0),
                      environmental=u.number("environmental", unc.environmental, minimum=0.0, maximum=1.0))
        u.finish()
        for key in ("modelling", "environmental"):
            if values[key] <= 0:
                raise u.error(key, f"must be in (0, 1], got {values[key]:g}")
        unc = Uncertainty(**values)
    return unc


def parse_params(data: dict, source: str) -> FepfParams:
    """The FEPF parameters a parsed TOML parameter file gives (docs/params-format.md):
    the genome checked, the design, the threshold and its uncertainties, the provenance."""
    top = Table(data, source, "")
    fepf = top.table("fepf")
    raw = fepf.raw("genome")
    if not isinstance(raw, list):
        raise fepf.error("genome", "must be an array of 25 numbers")
    genes = [check_number(v, source, f"fepf.genome[{i}]") for i, v in enumerate(raw)]
    try:
        genome = check_genome(genes)
    except GenomeError as exc:
        where = "fepf.genome" if exc.index is None else f"fepf.genome[{exc.index}]"
        raise InputError(source, where, str(exc)) from None
    threshold = fepf.raw("threshold", "tau1")
    if not isinstance(threshold, str):
        threshold = check_number(threshold, source, "fepf.threshold", positive=True)
    repulsive_max = fepf.number("repulsive_max", REPULSIVE_MAX, positive=True)
    monotone = fepf.raw("monotone_rules", False)
    if not isinstance(monotone, bool):
        raise fepf.error("monotone_rules", f"must be true or false, got {monotone!r}")
    fade = fepf.raw("goal_fade", False)
    if not isinstance(fade, bool):
        raise fepf.error("goal_fade", f"must be true or false, got {fade!r}")
    floor = fepf.integer("close_floor", 1, minimum=1, maximum=3)
    cooperation = fepf.choice("cooperation", COOPERATIONS, "none")
    fepf.finish()
    try:
        design = Design(repulsive_max, monotone, fade, floor, cooperation)
    except ValueError as exc:
        raise InputError(source, "fepf.repulsive_max", str(exc)) from None
    if floor > 1 and not np.array_equal(close_floor(genome, floor), genome):
        raise InputError(source, "fepf.genome", f"close_floor is {floor} but a cell of Table II's OBSDIST Close row "
                                                f"(P20-P22) is below it")
    if monotone and not is_monotone(genome):
        raise InputError(source, "fepf.genome", "monotone_rules is true but Table II (P20-P25) is not monotone: a "
                                                "closer or more head-on cell has a weaker term")

    unc = _uncertainty(top)
    try:
        threshold_m = unc.resolve(threshold)
    except ValueError as exc:
        raise InputError(source, "fepf.threshold", str(exc)) from None

    provenance = {}
    if top.has("provenance"):
        p = top.table("provenance")
        for key, value in p.data.items():
            p.raw(key)
            if not isinstance(value, (str, int, float, bool, list)):
                raise p.error(key, "must be a string, number, boolean or array")
            provenance[key] = value
    top.finish()
    return FepfParams(genome, threshold, threshold_m, unc, provenance, source, design)


def format_params(genome: np.ndarray, threshold: str | float, provenance: dict,
                  uncertainty: Uncertainty | None = None, design: Design = Design()) -> str:
    """A parameter file's text (the inverse of ``parse_params``)."""
    check_genome(genome)
    def value(v):
        if isinstance(v, str):
            return json.dumps(v)  # JSON string escapes are valid TOML basic strings
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)
    lines = ["[fepf]", "# the 25 genes P(1)..P(25) of Table III (see docs/model.md)"]
    genes = ", ".join(repr(float(x)) if i < 11 else str(int(x)) for i, x in enumerate(genome))
    lines.append(f"genome = [{genes}]")
    lines.append(f"threshold = {value(threshold)}   # tau1, tau2 or metres")
    if design != Design():
        lines.append(f"repulsive_max = {design.repulsive_max!r}   # FIS-2's output universe top (genome.Design)")
        lines.append(f"monotone_rules = {value(design.monotone_rules)}   # Table II monotone (genome.Design)")
        lines.append(f"goal_fade = {value(design.goal_fade)}   # obstacles beyond the goal push less (genome.Design)")
        if design.close_floor > 1:
            lines.append(f"close_floor = {design.close_floor}   # Table II's OBSDIST Close row at least this term")
        if design.cooperation != "none":
            lines.append(f"cooperation = {value(design.cooperation)}   # how another UAV pushes (genome.Design)")
    if uncertainty is not None:
        lines += ["", "[uncertainty]", f"max_radius_m = {uncertainty.max_radius_m!r}",
                  f"modelling = {uncertainty.modelling!r}", f"environmental = {uncertainty.environmental!r}"]
    lines += ["", "[provenance]"] + [f"{k} = {value(v)}" for k, v in provenance.items()]
    return "\n".join(lines) + "\n"
