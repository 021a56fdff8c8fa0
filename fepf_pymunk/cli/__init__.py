"""Layer 8, ``cli``: `python -m fepf_pymunk run|compare|generate|...`, one module per
subcommand group (``flying``: run, explain, picture; ``worlds``: generate, import-map,
validate; ``campaigns``: compare, contacts, matrix; ``options``: what they share), built
on the public API and the layers below. Bad input is one line on stderr and exit status 2.

May import: every layer.
"""

from __future__ import annotations

import argparse

from fepf_pymunk.cli import campaigns, flying, worlds
from fepf_pymunk.util.errors import guarded

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m fepf_pymunk",
                                     description="Fly, check and measure UAV collision-avoidance worlds.")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (flying, worlds, campaigns):
        group.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return guarded(lambda: args.func(args))
