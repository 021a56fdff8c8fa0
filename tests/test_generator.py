"""The Monte Carlo generator: valid, reproducible byte for byte, different for another seed."""

import math

import numpy as np

from conftest import run_cli
from fepf_pymunk.controllers.blocking import hull_gap
from fepf_pymunk.generator import GeneratorSettings, generate


def test_same_seed_same_bytes_other_seed_other_world(tmp_path):
    a, b, c = tmp_path / "a.toml", tmp_path / "b.toml", tmp_path / "c.toml"
    for path, seed in ((a, 7), (b, 7), (c, 8)):
        proc = run_cli("generate", "--uavs", "14", "--seed", seed, "--obstacles", "6", "-o", path)
        assert proc.returncode == 0, proc.stderr
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()
    assert run_cli("validate", a, c).returncode == 0


def test_generated_worlds_follow_the_protocol():
    s = GeneratorSettings()
    for seed in range(12):
        world = generate(14, seed, 6)
        assert len(world.uavs) == 14 and len(world.obstacles) == 6
        for u in world.uavs:
            assert 6.5 <= u.speed <= 7.5 and 0.2 <= u.radius <= 0.6
            start, goal = np.array(u.start), np.array(u.goal)
            # start in an edge band, goal in the band on the opposite side
            d_start = min(start[0], start[1], 300 - start[0], 300 - start[1])
            assert s.edge_margin - 1e-9 <= d_start <= s.band + 1e-9
            assert np.abs(goal - start).max() > 300 - 2 * s.band - 1e-9
        kinds = {o.name.rstrip("0123456789") for o in world.obstacles}
        assert kinds == {"triangle", "rectangle", "convex"}
        ends = np.array([u.start for u in world.uavs] + [u.goal for u in world.uavs])
        dist, _ = world.obstacle_set.surface(ends, hull=True)
        assert dist.min() >= s.goal_clearance - 1e-6  # no GNRON
        for k in range(6):
            for m in range(k + 1, 6):
                assert hull_gap(world, k, m) >= s.min_obstacle_gap - 1e-6  # no symmetric blocking


def test_bad_generator_arguments(tmp_path):
    proc = run_cli("generate", "--uavs", "0", "--seed", "1", "-o", tmp_path / "x.toml")
    assert proc.returncode == 2 and "--uavs" in proc.stderr and not (tmp_path / "x.toml").exists()
    proc = run_cli("generate", "--uavs", "400", "--seed", "1", "-o", tmp_path / "x.toml")
    assert proc.returncode == 2 and "cannot place" in proc.stderr and not (tmp_path / "x.toml").exists()


def test_radius_draws_cover_the_range():
    radii = [u.radius for seed in range(10) for u in generate(14, seed, 0).uavs]
    assert math.isclose(min(radii), 0.2, abs_tol=0.03) and math.isclose(max(radii), 0.6, abs_tol=0.03)


def test_committed_random_worlds_are_the_generators_output(tmp_path):
    """worlds/random-*.toml and worlds/training-random-*.toml are what the command in their
    first line writes, byte for byte."""
    import re
    import subprocess
    import sys

    from conftest import ROOT
    files = sorted((ROOT / "worlds").glob("*random-*.toml"))
    assert len(files) >= 3
    for path in files:
        command = re.match(r"# Random world: python -m fepf_pymunk (generate .*)", path.read_text().splitlines()[0])
        assert command, path
        out = tmp_path / path.name
        subprocess.run([sys.executable, "-m", "fepf_pymunk", *command.group(1).split(), "-o", str(out)], check=True,
                       cwd=ROOT, capture_output=True)
        assert out.read_text() == path.read_text(), path
