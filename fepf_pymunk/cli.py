"""`python -m fepf_pymunk run|validate ...`: bad input is one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from fepf_pymunk.errors import InputError

EXIT_BAD_INPUT = 2


def _cmd_validate(args) -> int:
    from fepf_pymunk.world import load_world
    bad = 0
    for path in args.files:
        try:
            world = load_world(path)
        except InputError as exc:
            print(exc, file=sys.stderr)
            bad += 1
            continue
        print(f"{path}: ok ({len(world.uavs)} UAVs, {len(world.obstacles)} obstacles)")
    return EXIT_BAD_INPUT if bad else 0


def _cmd_run(args) -> int:
    from fepf_pymunk import atomic
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.metrics import summarize, table
    from fepf_pymunk.simulation import fly
    from fepf_pymunk.world import load_world

    world = load_world(args.world)
    rng = np.random.default_rng(args.seed)
    try:
        controller = make_controller(args.controller, world, params=args.params, rng=rng)
    except ValueError as exc:
        raise InputError(args.world, "--controller", str(exc)) from None
    flight = fly(world, controller, seed=args.seed)
    summary = summarize(flight)
    print(table(summary))
    if args.json:
        atomic.write_text(args.json, json.dumps(summary, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m fepf_pymunk",
                                     description="Fly, check and measure UAV collision-avoidance worlds.")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a world file and print its metrics")
    run.add_argument("world", help="world file (TOML)")
    run.add_argument("--controller", default="direct", help="controller name (default: direct)")
    run.add_argument("--params", help="controller parameter file (TOML)")
    run.add_argument("--json", metavar="OUT.json", help="write the run summary as JSON")
    run.add_argument("--seed", type=int, default=0,
                     help="seed of the run's random generator, handed to the controller (default: 0)")
    run.set_defaults(func=_cmd_run)

    val = sub.add_parser("validate", help="check world files without flying them")
    val.add_argument("files", nargs="+", metavar="FILE")
    val.set_defaults(func=_cmd_validate)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
