"""Hostile inputs for the command lines, and the contract each one must meet.

Generated with hypothesis: world files (valid, mutated, malformed, special files) and
command lines (every subcommand of ``python -m fepf_pymunk`` and ``python -m tuning.ga``,
with odd values and bad output targets). Each example runs in a forked child (the
package stays imported, so an example costs its own work only) in a fresh folder, under
a memory limit and a time bound, and is classified:

- ``clean error``: exit 2, one line on stderr naming the file (or, for a bad flag,
  argparse's usage and one ``error:`` line), and no output left behind, not even a
  temporary one;
- ``correct run``: exit 0, every named output written, the summary sound (see ``check_run``);
- ``traceback``: an exception escaped, or the child died of a signal;
- ``hang``: the time bound passed;
- ``wrong result``: any other exit status, a half-written output, or exit 0 with a summary
  that cannot be right (a world that means nothing flown, a UAV home that never travelled
  there, a NaN in the numbers).

``tests/test_hostile.py`` runs a bounded number in CI; ``bench/bench_hostile.py`` runs many
and counts the outcomes (point ``PYTHONPATH`` at an older checkout to count "before").
"""

from __future__ import annotations

import io
import json
import math
import os
import resource
import signal
import sys
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import strategies as st

OUTCOMES = ("clean error", "correct run", "traceback", "hang", "wrong result")
MEMORY_LIMIT_BYTES = 6 * 1024 ** 3   # a child's address space; beyond it an allocation fails
REPO = Path(__file__).resolve().parents[1]

# ----------------------------------------------------------------------------- worlds

HEAD_ON = {
    "world": {"size": [300.0, 300.0], "dt": 0.05, "max_time": 120.0},
    "uav": [{"name": "east", "start": [50.0, 150.0], "goal": [250.0, 150.0], "radius": 0.6, "speed": 7.0},
            {"name": "west", "start": [250.0, 150.0], "goal": [50.0, 150.0], "radius": 0.6, "speed": 7.0}],
}
THREE_SHAPES = {
    "world": {"name": "three", "size": [200.0, 160.0], "dt": 0.05, "max_time": 90.0, "goal_tolerance": 1.0},
    "uav": [{"name": "a", "start": [10.0, 80.0], "goal": [190.0, 85.0], "radius": 0.5, "speed": 7.0},
            {"name": "b", "start": [100.0, 10.0], "goal": [95.0, 150.0], "radius": 0.4, "speed": 6.5},
            {"name": "c", "start": [190.0, 20.0], "goal": [20.0, 140.0], "radius": 0.45, "speed": 7.2}],
    "obstacle": [{"name": "disc", "circle": {"center": [60.0, 70.0], "radius": 6.0}},
                 {"name": "u", "polygon": [[120.0, 60.0], [140.0, 60.0], [140.0, 80.0], [120.0, 80.0],
                                          [120.0, 75.0], [135.0, 75.0], [135.0, 65.0], [120.0, 65.0]]},
                 {"name": "cloud", "points": [[90.0, 110.0], [98.0, 112.0], [95.0, 120.0], [92.0, 115.0]]}],
}
WINDY = {**HEAD_ON,
         "wind": {"velocity": [4.0, 1.0], "turbulence": {"sigma_mps": 1.5, "length_m": 150.0}, "drag_n_s_per_m": 0.5,
                  "gust": [{"amplitude_mps": 6.0, "length_m": 40.0, "direction_deg": 90.0, "start_s": 3.0}],
                  "random_gusts": {"rate_per_s": 0.05, "amplitude_mps": 5.0, "length_m": 50.0}},
         "sensing": {"position_noise_m": 0.3, "velocity_noise_mps": 0.2, "range_m": 40.0, "delay_steps": 2}}
ROUTED = {**THREE_SHAPES, "world": {**THREE_SHAPES["world"], "name": "routed", "walls": True, "route": "auto"}}
BASES = (HEAD_ON, THREE_SHAPES, WINDY, ROUTED)
MAPS = ("type octile\nheight 4\nwidth 6\nmap\n......\n.@@@..\n...@..\n......\n",   # a good one
        "type octile\nheight 4\nwidth 6\nmap\n......\n.@@@..\n...@..\n",            # a row short
        "type octile\nheight 2\nwidth 3\nmap\n.x.\n...\n",                             # an unknown symbol
        "type grid\nheight 1\nwidth 1\nmap\n.\n", "", "type octile\nheight 99999999\nwidth 99999999\nmap\n",
        "type octile\nheight 2\nwidth 2\nmap\n@@\n@@\n")                              # nowhere free
SCENS = ("version 1\n0\tm.map\t6\t4\t0\t0\t5\t3\t7.0\n", "version 1\n0\tm.map\t6\t4\t2\t1\t5\t3\t7.0\n",
         "version 1\n0\tm.map\t9\t9\t0\t0\t5\t3\t7.0\n", "version 2\n", "version 1\n0\tm.map\t6\t4\t0\t0\n",
         "version 1\n0\tm.map\t6\t4\t0\t0\t5\t3\tnan\n")

HOSTILE_NUMBERS = (0, 0.0, -0.0, -1, -1e-9, 1e-300, 1e-12, 1e-6, 1e-3, 0.5, 7, 1e3, 1e6, 1e9, 1e12, 1e200,
                   1e308, -1e308, 9223372036854775807, -9223372036854775808, math.nan, math.inf, -math.inf)
HOSTILE_VALUES = HOSTILE_NUMBERS + ("7", "", True, [], {}, [1.0], [1.0, 2.0, 3.0], [[1.0, 2.0]])
HOSTILE_NAMES = ("", " ", "a\x00b", "\x1b[31mred\x1b[0m", "tab\there", "line\nbreak", "x" * 5000, "é∂ƒ", "east")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string (escapes included)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """A small TOML writer: top-level tables and arrays of tables, inline below that."""
    lines: list[str] = []
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items()]
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            for item in value:
                lines.append(f"[[{key}]]")
                lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in item.items()]
        else:
            lines.insert(0, f"{json.dumps(key)} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def _leaves(data, prefix=()):
    """Every (path, value) below data, lists and tables included."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield prefix + (k,), v
            yield from _leaves(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield prefix + (i,), v
            yield from _leaves(v, prefix + (i,))


def _set(data, path, value):
    for p in path[:-1]:
        data = data[p]
    data[path[-1]] = value


def _delete(data, path):
    for p in path[:-1]:
        data = data[p]
    del data[path[-1]]


def _copy(data):
    return json.loads(json.dumps(data))


@st.composite
def mutated_world(draw) -> dict:
    """A base world with one to three hostile edits."""
    data = _copy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _leaves(data)]
        kind = draw(st.sampled_from(("number", "number", "number", "delete", "unknown", "name", "geometry")))
        if kind == "number" and paths:
            numeric = [p for p, v in _leaves(data) if isinstance(v, (int, float)) and not isinstance(v, bool)]
            path = draw(st.sampled_from(numeric or paths))
            try:
                _set(data, path, draw(st.sampled_from(HOSTILE_VALUES)))
            except (KeyError, IndexError, TypeError):
                pass
        elif kind == "delete" and paths:
            try:
                _delete(data, draw(st.sampled_from(paths)))
            except (KeyError, IndexError, TypeError):
                pass
        elif kind == "unknown":
            table = draw(st.sampled_from(("world", "uav", "top")))
            if table == "world" and isinstance(data.get("world"), dict):
                data["world"]["colour"] = "red"
            elif table == "uav" and isinstance(data.get("uav"), list) and data["uav"]:
                data["uav"][0]["mass"] = 1.0
            else:
                data["extra"] = {"x": 1}
        elif kind == "name":
            where = draw(st.sampled_from(("world", "uav", "obstacle")))
            name = draw(st.sampled_from(HOSTILE_NAMES))
            if where == "world" and isinstance(data.get("world"), dict):
                data["world"]["name"] = name
            elif isinstance(data.get(where), list) and data[where] and isinstance(data[where][-1], dict):
                data[where][-1]["name"] = name
        else:
            data = draw(geometry_edit(data))
    return data


@st.composite
def geometry_edit(draw, data: dict) -> dict:
    """Geometry that parses but may mean nothing: giant UAVs, far coordinates, big or
    twisted polygons, many UAVs."""
    what = draw(st.sampled_from(("giant", "far", "far-polygon", "bowtie", "collinear", "many-vertices",
                                 "concave-many", "many-uavs", "tiny", "fast")))
    obstacles = data.setdefault("obstacle", [])
    if not isinstance(obstacles, list):
        return data
    uavs = data.get("uav") if isinstance(data.get("uav"), list) else []
    if what == "giant" and uavs and isinstance(uavs[0], dict):
        uavs[0]["radius"] = draw(st.sampled_from((150.0, 500.0, 1e6)))
    elif what == "far":
        scale = draw(st.sampled_from((1e15, 1e200, 1e300)))
        data["world"] = {**(data.get("world") if isinstance(data.get("world"), dict) else {}),
                         "size": [scale * 3, scale * 3]}
        for u in uavs:
            if isinstance(u, dict):
                u["start"], u["goal"] = [scale, scale], [2 * scale, 2 * scale + 1]
    elif what == "far-polygon":
        c = draw(st.sampled_from((1e200, 1e307, 1.7e308)))
        obstacles.append({"polygon": [[c, c], [c * 0.5, c], [c, c * 0.5]]})
    elif what == "bowtie":
        obstacles.append({"polygon": [[150.0, 20.0], [160.0, 30.0], [160.0, 20.0], [150.0, 30.0]]})
    elif what == "collinear":
        obstacles.append({"points": [[150.0, 20.0], [151.0, 21.0], [152.0, 22.0]]})
    elif what in ("many-vertices", "concave-many"):
        n = draw(st.sampled_from((500, 2000, 5000)))
        pts = []
        for k in range(n):
            a = 2 * math.pi * k / n
            r = 8.0 if what == "many-vertices" or k % 2 == 0 else 5.0
            pts.append([150.0 + r * math.cos(a), 20.0 + r * math.sin(a)])
        obstacles.append({"polygon": pts})
    elif what == "many-uavs":
        n = draw(st.sampled_from((200, 2000)))
        data["uav"] = [{"start": [5.0 + 2.0 * (k % 140), 5.0 + 2.0 * (k // 140)],
                        "goal": [5.0 + 2.0 * (k % 140), 295.0 - 2.0 * (k // 140)], "radius": 0.3, "speed": 7.0}
                       for k in range(n)]
        data["obstacle"] = []
        data["world"] = {"size": [300.0, 300.0], "dt": 0.05, "max_time": 5.0}
    elif what == "tiny" and uavs and isinstance(uavs[0], dict):
        uavs[0]["radius"] = draw(st.sampled_from((1e-300, 1e-12, 1e-6)))
    elif what == "fast" and uavs and isinstance(uavs[0], dict):
        uavs[0]["speed"] = draw(st.sampled_from((1e4, 1e6, 1e9)))
    return data


@st.composite
def world_file(draw) -> tuple[str, bytes | str]:
    """(kind, content): a TOML text, raw bytes, or a special file ("fifo", "dir", "devzero", "missing")."""
    kind = draw(st.sampled_from(("valid", "mutated", "mutated", "mutated", "mutated", "raw", "special")))
    if kind == "valid":
        return "toml", to_toml(_copy(draw(st.sampled_from(BASES))))
    if kind == "mutated":
        return "toml", to_toml(draw(mutated_world()))
    if kind == "raw":
        which = draw(st.sampled_from(("nested-array", "nested-table", "bad-utf8", "truncated", "empty",
                                      "duplicate", "binary", "array-top")))
        text = to_toml(_copy(HEAD_ON))
        if which == "nested-array":
            depth = draw(st.sampled_from((100, 2000, 100000)))
            return "toml", text + "deep = " + "[" * depth + "]" * depth + "\n"
        if which == "nested-table":
            depth = draw(st.sampled_from((100, 2000, 50000)))
            return "toml", text + "deep = " + "{a = " * depth + "1" + "}" * depth + "\n"
        if which == "bad-utf8":
            return "bytes", text.encode() + b"\n# \xff\xfe\xfa\n"
        if which == "truncated":
            return "toml", text[: draw(st.integers(1, len(text) - 1))]
        if which == "empty":
            return "toml", ""
        if which == "duplicate":
            return "toml", text.replace("[world]", "[world]\ndt = 0.1", 1)
        if which == "binary":
            return "bytes", bytes(range(256)) * 4
        return "toml", "uav = 3\n" + text.split("\n", 1)[1]
    return "special", draw(st.sampled_from(("fifo", "dir", "devzero", "missing")))


# ----------------------------------------------------------------------------- command lines

@dataclass
class Example:
    """One command line with the files it reads."""

    entry: str                                   # "cli" or "ga"
    argv: list[str]
    files: dict[str, tuple[str, object]] = field(default_factory=dict)   # name -> (kind, content)
    outputs: list[str] = field(default_factory=list)                     # the output targets named
    world: str | None = None                     # the world file a summary is checked against

    def describe(self) -> str:
        kinds = {k: (v[0] if v[0] != "special" else v[1]) for k, v in self.files.items()}
        return f"{self.entry} {' '.join(self.argv)}  files={kinds}"


def _target(draw, name: str) -> str:
    """An output target: usually fine, sometimes impossible."""
    return draw(st.sampled_from((name, name, name, f"new/sub/{name}", "adir", f"world.toml/{name}",
                                 f"/proc/fepf-nope/{name}", "")))


HOSTILE_INTS = ("0", "1", "-1", "-2", "3", "1000", "100000", "99999999999999999999", "nan", "x", "2.5", "")
HOSTILE_FLOATS = ("0", "-5", "1e-3", "0.5", "4", "inf", "nan", "1e308", "x", "")
CONTROLLERS = ("direct", "apf", "epf", "fepf", "fepf1", "fepf2", "fepf-handset", "orca", "bogus", "")


@st.composite
def run_command(draw) -> Example:
    kind, content = draw(world_file())
    ex = Example("cli", ["run", "world.toml"], {"world.toml": (kind, content)}, world="world.toml")
    controller = draw(st.sampled_from(CONTROLLERS[:8]) if draw(st.booleans()) else st.sampled_from(CONTROLLERS))
    if draw(st.integers(0, 5)) == 0:
        controller = ",".join(draw(st.lists(st.sampled_from(CONTROLLERS), min_size=1, max_size=3)))
        ex.argv += ["--compare", controller]
    else:
        ex.argv += ["--controller", controller]
    if draw(st.booleans()):
        target = _target(draw, "out.json")
        ex.argv += ["--json", target]
        ex.outputs.append(target)
    if draw(st.integers(0, 3)) == 0:
        target = _target(draw, "plot.png")
        ex.argv += ["--plot", target]
        ex.outputs.append(target)
    if draw(st.integers(0, 3)) == 0:
        ex.argv += ["--seed", draw(st.sampled_from(HOSTILE_INTS))]
    if draw(st.integers(0, 4)) == 0:
        pkind = draw(st.sampled_from(("shipped", "bad", "missing")))
        if pkind == "shipped":
            ex.argv += ["--params", str(REPO / "fepf_pymunk" / "data" / "fepf-default.toml")]
        elif pkind == "bad":
            ex.files["params.toml"] = ("toml", draw(st.sampled_from(
                ("[fepf]\ngenome = [1, 2]\n", "[fepf]\ngenome = 3\n", "x = 1\n", "[fepf\n"))))
            ex.argv += ["--params", "params.toml"]
        else:
            ex.argv += ["--params", "nope.toml"]
    if draw(st.integers(0, 4)) == 0:
        ex.argv += ["--explain", draw(st.sampled_from(("east@5", "east@-5", "east@nan", "east@inf", "nobody@5",
                                                       "east", "@", "a@1e308")))]
    if draw(st.integers(0, 4)) == 0:
        ex.argv += ["--follow", draw(st.sampled_from(("east", "a", "nobody", "")))]
    if draw(st.integers(0, 4)) == 0:
        ex.argv += ["--record-every", draw(st.sampled_from(HOSTILE_INTS))]
    if draw(st.integers(0, 6)) == 0:
        target = _target(draw, "flight.mp4")
        ex.argv += ["--video", target, "--width", draw(st.sampled_from(("160", "0", "-5", "100000", "x"))),
                    "--speedup", draw(st.sampled_from(("30", "0.001", "inf", "nan", "-1", "0"))),
                    "--fps", draw(st.sampled_from(("5", "0", "-1", "1000")))]
        ex.outputs.append(target)
    if draw(st.integers(0, 6)) == 0:
        target = _target(draw, "snap.png")
        ex.argv += ["--snapshot", target + "@" + draw(st.sampled_from(("3", "-1", "nan", "1e9", "x", ""))),
                    "--width", "160"]
        ex.outputs.append(target)
    if draw(st.integers(0, 6)) == 0:
        ex.argv += ["--zoom", draw(st.sampled_from(HOSTILE_FLOATS))]
    if draw(st.integers(0, 5)) == 0:  # the clutter reading's overrides
        ex.argv += [draw(st.sampled_from(("--route", "--steering", "--blocking"))),
                    draw(st.sampled_from(("auto", "none", "hull", "pieces", "paper", "passable", "x", "")))]
    if draw(st.integers(0, 4)) == 0:  # the disturbance overrides
        flag = draw(st.sampled_from(("--wind", "--turbulence", "--gusts", "--noise", "--sensing-range", "--delay")))
        value = draw(st.sampled_from(("5,0", "1e9,0", "nan,0", "x", "", "light", "severe", "2,100", "0,-1", "0.02",
                                      "0.02,8,60", "11", "1,2", "inf", "-3", "3", "0.3,0.2")))
        ex.argv += [f"{flag}={value}"]
    ex.argv.append("--quiet")
    return ex


@st.composite
def other_command(draw) -> Example:
    which = draw(st.sampled_from(("validate", "generate", "picture", "matrix", "explain", "compare",
                                  "contacts", "ga", "bogus", "import-map", "layout")))
    kind, content = draw(world_file())
    files = {"world.toml": (kind, content)}
    if which == "validate":
        return Example("cli", ["validate", "world.toml"], files)
    if which == "generate":
        target = _target(draw, "gen.toml")
        argv = ["generate", "--uavs", draw(st.sampled_from(("4", "0", "-1", "1", "14", "1000", "100000", "x"))),
                "--seed", draw(st.sampled_from(HOSTILE_INTS)), "-o", target]
        if draw(st.booleans()):
            argv += ["--obstacles", draw(st.sampled_from(HOSTILE_INTS))]
        return Example("cli", argv, {}, [target])
    if which == "import-map":
        target = _target(draw, "map.toml")
        files = {"m.map": ("toml", draw(st.sampled_from(MAPS)))}
        argv = ["import-map", "m.map", "-o", target]
        if draw(st.booleans()):
            files["m.scen"] = ("toml", draw(st.sampled_from(SCENS)))
            argv += ["--scen", "m.scen"]
        if draw(st.booleans()):
            argv += ["--agents", draw(st.sampled_from(("1", "2", "0", "-1", "1000", "x")))]
        if draw(st.integers(0, 2)) == 0:
            argv += ["--cell", draw(st.sampled_from(("5", "0", "-1", "nan", "inf", "1e9", "0.9")))]
        return Example("cli", argv, files, [target])
    if which == "layout":
        target = _target(draw, "clutter.toml")
        argv = ["generate", "--layout", draw(st.sampled_from(("rooms", "maze", "city", "warehouse", "forest", "cells",
                                                              "castle"))),
                "--size", draw(st.sampled_from(("12,12", "16,10", "3,3", "5000,5000", "x", "10"))),
                "--uavs", draw(st.sampled_from(("2", "0", "1000000", "x"))),
                "--seed", draw(st.sampled_from(HOSTILE_INTS)), "-o", target]
        if draw(st.booleans()):
            argv += ["--density", draw(st.sampled_from(("0", "0.5", "1", "1.5", "-0.1", "nan")))]
        return Example("cli", argv, {}, [target])
    if which == "picture":
        target = _target(draw, "world.png")
        return Example("cli", ["picture", "world.toml", "-o", target], files, [target])
    if which == "matrix":
        target = _target(draw, "matrix.md")
        ctrls = ",".join(draw(st.lists(st.sampled_from(CONTROLLERS), min_size=1, max_size=3)))
        return Example("cli", ["matrix", "world.toml", "--controllers", ctrls, "--out", target], files, [target])
    if which == "explain":
        argv = ["explain"]
        if draw(st.booleans()):
            files = {"params.toml": draw(st.sampled_from((
                ("toml", "[fepf]\ngenome = [1, 2]\n"), ("toml", "[fepf\n"), ("special", "dir"), ("special", "missing"),
                ("toml", (REPO / "fepf_pymunk" / "data" / "fepf-default.toml").read_text()))))}
            argv.append("params.toml")
        else:
            files = {}
        if draw(st.booleans()):
            target = _target(draw, "mf.png")
            argv += ["--plot", target]
            return Example("cli", argv, files, [target])
        return Example("cli", argv, files)
    if which == "compare":
        target = _target(draw, "cmp")
        argv = ["compare", "--controllers", ",".join(draw(st.lists(st.sampled_from(("epf", "direct", "bogus", "")),
                                                                  min_size=1, max_size=2))),
                "--uavs", draw(st.sampled_from(("4", "4,6", "0", "-4", "1000", "x", "", "4,,6"))),
                "--cases", draw(st.sampled_from(("1", "0", "-1", "x"))),
                "--seed", draw(st.sampled_from(("0", "-1", "x"))),
                "--workers", draw(st.sampled_from(("1", "0", "-2", "2", "x"))), "--out", target, "--quiet"]
        return Example("cli", argv, {}, [target])
    if which == "contacts":
        target = _target(draw, "contacts.csv")
        return Example("cli", ["contacts", draw(st.sampled_from(("nowhere", "adir", "world.toml"))),
                               "--workers", "1", "--out", target], files, [target])
    if which == "ga":
        target = _target(draw, "tuned.toml")
        argv = ["--world", "world.toml", "--seed", draw(st.sampled_from(("1", "-1", "x"))),
                "--population", draw(st.sampled_from(("4", "2", "0", "-3", "x"))),
                "--generations", draw(st.sampled_from(("1", "2", "0", "-1"))),
                "--workers", draw(st.sampled_from(("1", "0", "-2"))), "--out", target, "--quiet"]
        if draw(st.integers(0, 3)) == 0:
            argv.append("--resume")
        if draw(st.integers(0, 3)) == 0:
            argv += ["--elitism", draw(st.sampled_from(("0.2", "-1", "2", "nan")))]
        return Example("ga", argv, files, [target])
    return Example("cli", [draw(st.sampled_from(("bogus", "--bogus", "run", "")))], {})


def example() -> st.SearchStrategy[Example]:
    return st.one_of(run_command(), run_command(), other_command())


# ----------------------------------------------------------------------------- running

@dataclass
class Result:
    outcome: str
    status: int | None
    stderr: str
    detail: str = ""
    seconds: float = 0.0


def _materialise(ex: Example, folder: Path) -> None:
    (folder / "adir").mkdir(exist_ok=True)
    for name, (kind, content) in ex.files.items():
        path = folder / name
        if kind == "toml":
            path.write_text(content, encoding="utf-8")
        elif kind == "bytes":
            path.write_bytes(content)
        elif content == "fifo":
            os.mkfifo(path)
        elif content == "dir":
            path.mkdir()
        elif content == "devzero":
            path.symlink_to("/dev/zero")
        # "missing": nothing


def _child(ex: Example, folder: Path) -> None:
    os.setpgid(0, 0)
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    os.chdir(folder)
    out = os.open(folder / ".stdout", os.O_WRONLY | os.O_CREAT)
    err = os.open(folder / ".stderr", os.O_WRONLY | os.O_CREAT)
    os.dup2(out, 1)
    os.dup2(err, 2)
    # under pytest sys.stdout/err are capture objects, not fds 1 and 2: point them at the files
    sys.stdout = os.fdopen(1, "w", buffering=1, closefd=False)
    sys.stderr = os.fdopen(2, "w", buffering=1, closefd=False)
    sys.stdin = io.StringIO("")
    code = 0
    try:
        if ex.entry == "ga":
            from tuning.ga import main
        else:
            from fepf_pymunk.cli import main
        code = main(list(ex.argv))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        traceback.print_exc()
        code = 99
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code if isinstance(code, int) else 1)


def _files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if not p.name.startswith(".std")}


_WARM = False


def warm() -> None:
    """Import and compile everything once in the parent, so that each forked child pays
    only for its own work (numba's compiled steps are inherited, not rebuilt)."""
    global _WARM
    if _WARM:
        return
    import fepf_pymunk.cli  # noqa: F401
    import tuning.ga  # noqa: F401
    from fepf_pymunk.controllers import make_controller
    from fepf_pymunk.simulation.flight import fly
    from fepf_pymunk.world.spec import parse_world
    world = parse_world(tomllib.loads(to_toml(THREE_SHAPES)), "<warm>")
    for name in ("epf", "fepf", "apf", "orca"):
        fly(world, make_controller(name, world), max_time=1.0)
    _WARM = True


def execute(ex: Example, folder: Path, time_bound: float = 60.0) -> Result:
    """Run one example in a forked child in ``folder`` and classify what it did."""
    warm()
    folder.mkdir(parents=True, exist_ok=True)
    _materialise(ex, folder)
    before = _files_in(folder)
    sys.stdout.flush()
    sys.stderr.flush()
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        _child(ex, folder)
    status = None
    while True:
        done, raw = os.waitpid(pid, os.WNOHANG)
        if done:
            status = raw
            break
        if time.monotonic() - t0 > time_bound:
            _kill_group(pid)
            os.waitpid(pid, 0)
            break
        time.sleep(0.01)
    seconds = time.monotonic() - t0
    _kill_group(pid)  # whatever it left behind (workers) goes too
    stderr = (folder / ".stderr").read_text(errors="replace") if (folder / ".stderr").exists() else ""
    if status is None:
        return Result("hang", None, stderr, f"still running after {time_bound:g} s", seconds)
    if os.WIFSIGNALED(status):
        return Result("traceback", None, stderr, f"killed by signal {os.WTERMSIG(status)}", seconds)
    code = os.WEXITSTATUS(status)
    if code == 99 or "Traceback (most recent call last)" in stderr:
        last = [line for line in stderr.splitlines() if line.strip()]
        return Result("traceback", code, stderr, last[-1] if last else "", seconds)
    after = _files_in(folder)
    new = sorted(after - before)
    if code == 2:
        lines = [line for line in stderr.splitlines() if line.strip()]
        argparse_error = bool(lines) and ": error: " in lines[-1] and lines[0].startswith("usage:")
        if not (argparse_error or len(lines) == 1):
            return Result("wrong result", code, stderr, f"{len(lines)} lines on stderr", seconds)
        if new:
            return Result("wrong result", code, stderr, f"left behind {new[:3]}", seconds)
        return Result("clean error", code, stderr, lines[-1] if lines else "", seconds)
    if code != 0:
        return Result("wrong result", code, stderr, f"exit status {code}", seconds)
    problem = check_run(ex, folder, new)
    if problem:
        return Result("wrong result", 0, stderr, problem, seconds)
    return Result("correct run", 0, stderr, "", seconds)


def _kill_group(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _meaningless(world: dict) -> str:
    """Why a world flown with exit 0 cannot have meant anything, judged from the file alone."""
    try:
        w, h = (float(x) for x in world["world"]["size"])
        uavs = world["uav"]
    except (KeyError, TypeError, ValueError):
        return ""
    if max(w, h) > 1e7:
        return f"a region of {max(w, h):g} m: beyond the range where a 0.1 m substep is resolved"
    for u in uavs:
        try:
            r = float(u["radius"])
        except (KeyError, TypeError, ValueError):
            continue
        if r > min(w, h) / 4:
            return f"a UAV of radius {r:g} m in a {w:g} x {h:g} m region"
    for o in world.get("obstacle", []):
        pts = o.get("polygon") or o.get("points") or []
        if any(abs(float(c)) > 1e7 for p in pts for c in p if isinstance(c, (int, float))):
            return "an obstacle beyond 1e7 m"
    return ""


def check_run(ex: Example, folder: Path, new: list[str]) -> str:
    """'' if a successful run's outputs are sound, else what is wrong."""
    temporaries = [n for n in new if Path(n).name.startswith(".") and ".tmp" in n]
    if temporaries:
        return f"temporary left behind: {temporaries[:2]}"
    for target in ex.outputs:
        path = folder / target
        if not path.exists() or (path.is_file() and path.stat().st_size == 0):
            return f"exit 0 without the output {target!r}"
    if ex.world and ex.files.get(ex.world, ("",))[0] == "toml":
        try:
            world = tomllib.loads(ex.files[ex.world][1])
        except tomllib.TOMLDecodeError:
            world = None
        if world is not None:
            why = _meaningless(world)
            if why:
                return f"flew a meaningless world ({why})"
    json_out = next((ex.argv[i + 1] for i, a in enumerate(ex.argv) if a == "--json"), None)
    if json_out and ex.world:
        summary = json.loads((folder / json_out).read_text())
        for run in summary.get("runs", [summary]):
            problem = _check_summary(run, tomllib.loads(ex.files[ex.world][1]))
            if problem:
                return problem
    return ""


def _check_summary(run: dict, world: dict) -> str:
    reached = [u for u in run["uavs"] if u["reached"]]
    if run["arrived"] != len(reached) or run["all_arrived"] != (len(reached) == len(run["uavs"])):
        return "arrival counts disagree"
    tol = float(world["world"].get("goal_tolerance", 1.0))
    for spec, u in zip(world["uav"], run["uavs"]):
        for key in ("path_length_m", "min_separation_m"):
            if u[key] is not None and not math.isfinite(u[key]):
                return f"{u['name']}: {key} is {u[key]}"
        straight = math.dist(spec["start"], spec["goal"])
        if u["reached"] and u["path_length_m"] < straight - tol - 1e-6:
            return f"{u['name']} home after {u['path_length_m']:g} m of a {straight:g} m straight line"
    return ""
