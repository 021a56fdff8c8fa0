"""The generated crowd world sets, each from its own seeds so that no world is in two:

    python -m tuning.crowd_sets suite        # worlds/crowd/: the evaluation suite (never trained or chosen on)
    python -m tuning.crowd_sets training     # worlds/crowd-training/: the GA's crowds and where the rules are chosen
    python -m tuning.crowd_sets validation   # worlds/crowd-validation/: flown by the GA, never selected by
    python -m tuning.crowd_sets holdout      # worlds/crowd-holdout/: made after every choice, flown once

Every set has each of the eight crowd kinds (world.crowds.CROWDS) at several sizes, the
passage kinds at several widths, some in wind. The suite runs from 16 to 1,000 UAVs; the
training and validation sets stay small (the GA flies them every generation). A set is
rewritten byte for byte from its seeds; ``--check`` only verifies the files on disk.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from fepf_pymunk.world.crowds import CROWDS, Crowd, generate_crowd

ROOT = Path(__file__).resolve().parents[1]
WIND = '\n[wind]\nvelocity = [3.0, 1.0]    # [m/s]\nturbulence = "{level}"\n'


@dataclass(frozen=True)
class WorldSet:
    folder: str
    seed: int                                   # world k of kind i uses seed + 100 i + k
    uavs: dict[str, tuple[int, ...]]            # per kind: the worlds' UAV counts (one world each)
    passages: dict[str, tuple[float, ...]]      # per passage kind: the widths [m], cycled through
    windy: dict[str, tuple[int, ...]]           # per kind: which worlds fly in wind (indices) ...
    wind_levels: tuple[str, ...] = ("light", "moderate")   # ... at these levels, in turn


SETS = {
    "suite": WorldSet(
        "worlds/crowd", 1000,
        {"antipodal": (16, 50, 100, 200, 1000), "crossing": (16, 40, 80, 200, 400),
         "swap": (16, 40, 100, 200, 300), "dense": (16, 50, 100, 200, 300), "blocks": (16, 40, 100, 200, 300),
         "corridor": (16, 40, 100, 150, 60), "doorway": (16, 40, 60, 100, 40), "bottleneck": (16, 40, 60, 120, 60)},
        {"corridor": (14.0, 14.0, 14.0, 14.0, 8.0), "doorway": (6.0, 6.0, 6.0, 6.0, 4.0),
         "bottleneck": (4.0, 4.0, 4.0, 4.0, 6.0)},
        {"antipodal": (1,), "crossing": (2,), "swap": (1,), "dense": (2,), "blocks": (1,), "corridor": (1,),
         "doorway": (2,), "bottleneck": (1,)}),
    "training": WorldSet(
        "worlds/crowd-training", 2000,
        {"antipodal": (12, 24, 40), "crossing": (12, 24, 40), "swap": (12, 24, 40), "dense": (12, 24, 40),
         "blocks": (12, 24, 40), "corridor": (12, 24, 40), "doorway": (12, 24, 40), "bottleneck": (12, 24, 40)},
        {"corridor": (14.0, 10.0, 14.0), "doorway": (6.0, 6.0, 5.0), "bottleneck": (4.0, 5.0, 4.0)},
        {kind: (1,) for kind in CROWDS}),
    "validation": WorldSet(
        "worlds/crowd-validation", 3000,
        {kind: (20, 36) for kind in CROWDS},
        {"corridor": (14.0, 10.0), "doorway": (6.0, 5.0), "bottleneck": (4.0, 5.0)},
        {kind: (0,) for kind in CROWDS}),
    "holdout": WorldSet(
        "worlds/crowd-holdout", 4000,
        {kind: (32, 80, 152) for kind in CROWDS},
        {"corridor": (12.0, 14.0, 10.0), "doorway": (5.0, 6.0, 7.0), "bottleneck": (4.0, 5.0, 6.0)},
        {kind: (1,) for kind in CROWDS}),
}


def world_texts(name: str) -> dict[str, str]:
    """File name -> text of every world of set ``name``."""
    spec = SETS[name]
    out = {}
    for ki, kind in enumerate(CROWDS):
        for k, uavs in enumerate(spec.uavs[kind]):
            widths = spec.passages.get(kind)
            passage = widths[k % len(widths)] if widths else None
            file_name = f"{kind}-{k + 1:02d}"
            world, text = generate_crowd(Crowd(kind, uavs, passage=passage), spec.seed + 100 * ki + k, name=file_name)
            if k in spec.windy.get(kind, ()):
                level = spec.wind_levels[spec.windy[kind].index(k) % len(spec.wind_levels)]
                text = text.rstrip("\n") + "\n" + WIND.format(level=level)
            out[f"{file_name}.toml"] = text
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tuning.crowd_sets", description=__doc__.split("\n\n")[0])
    parser.add_argument("set", choices=sorted(SETS))
    parser.add_argument("--check", action="store_true", help="only check the files on disk")
    args = parser.parse_args(argv)
    folder = ROOT / SETS[args.set].folder
    texts = world_texts(args.set)
    if args.check:
        bad = [n for n, t in texts.items() if not (folder / n).is_file() or (folder / n).read_text() != t]
        print(f"{len(texts) - len(bad)}/{len(texts)} files as their seeds give"
              + (f"; differ: {', '.join(bad)}" if bad else ""))
        return 1 if bad else 0
    import tomllib

    from fepf_pymunk.util import atomic
    from fepf_pymunk.world.spec import parse_world
    folder.mkdir(parents=True, exist_ok=True)
    for n, t in texts.items():
        parse_world(tomllib.loads(t), str(folder / n))   # what is written must load (the wind section too)
        atomic.write_text(folder / n, t)
    print(f"wrote {len(texts)} worlds to {folder.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
