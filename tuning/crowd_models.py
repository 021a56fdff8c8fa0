"""FEPF1 and FEPF2 with the crowd rules (docs/crowds.md): the shipped genomes
(tuning/results/fepf1.toml, fepf2.toml), unchanged, decoded with the crowd rules between
UAVs (``cooperation = "crowd"``, controllers/cooperation.py) in place of the paper's
reading, written as tuning/results/crowd/fepf1.toml and fepf2.toml (``fepf1-crowd``,
``fepf2-crowd``). Not retrained: the genome is the one the GA chose with the paper's
reading; the provenance says so and names the file it came from with its SHA-256.

    python -m tuning.crowd_models

The GA's retrainings in the crowd design (records, not shipped: docs/crowds.md) fly as
plugin controllers: ``--controllers tuning.crowd_models:ga_fepf1`` (``ga_fepf2``), with
``+shield`` like any other.
"""

from __future__ import annotations

import hashlib
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {"fepf1": ROOT / "tuning" / "results" / "fepf1.toml", "fepf2": ROOT / "tuning" / "results" / "fepf2.toml"}
OUT = ROOT / "tuning" / "results" / "crowd"


def crowd_model(source: Path) -> str:
    """The parameter file of ``source``'s genome with the crowd rules on."""
    from fepf_pymunk.fuzzy.params import format_params, load_params
    p = load_params(source)
    provenance = {"method": "the shipped genome with the crowd rules between UAVs (python -m tuning.crowd_models); "
                            "not retrained",
                  "genome_from": source.relative_to(ROOT).as_posix(),
                  "genome_from_sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
                  "cooperation": "crowd"}
    return format_params(p.genome, p.threshold, provenance, design=replace(p.design, cooperation="crowd"))


def _ga_model(name: str, world, params=None):
    from fepf_pymunk.controllers.fepf import Fepf
    from fepf_pymunk.fuzzy.params import load_params
    if params is not None:
        raise ValueError(f"{name} is a recorded parameter file; use --controller fepf --params FILE")
    return Fepf.build(world, load_params(OUT / f"{name}.toml"), name=name)


def ga_fepf1(world, params=None):
    """FEPF1 as the GA retrained it with crowds (tuning/results/crowd/fepf1-ga.toml)."""
    return _ga_model("fepf1-ga", world, params)


def ga_fepf2(world, params=None):
    """FEPF2 as the GA retrained it with crowds (tuning/results/crowd/fepf2-ga.toml)."""
    return _ga_model("fepf2-ga", world, params)


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from fepf_pymunk.util import atomic
    OUT.mkdir(parents=True, exist_ok=True)
    for name, source in SOURCES.items():
        atomic.write_text(OUT / f"{name}.toml", crowd_model(source))
        print(f"wrote {(OUT / f'{name}.toml').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
