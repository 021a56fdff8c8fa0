import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
WORLDS = ROOT / "worlds"


def world_text(uavs: str, obstacles: str = "", *, size="[300.0, 300.0]", dt=0.05, max_time=120.0,
               extra: str = "") -> str:
    return textwrap.dedent(f"""
        [world]
        size = {size}
        dt = {dt}
        max_time = {max_time}
        {extra}
    """) + textwrap.dedent(uavs) + textwrap.dedent(obstacles)


@pytest.fixture
def write_world(tmp_path):
    def write(text: str, name: str = "w.toml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path
    return write


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "fepf_pymunk", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, env=env, timeout=600)
