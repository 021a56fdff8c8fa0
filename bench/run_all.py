"""The whole benchmark suite, one script after another; each prints its figures beside
their references measured in the same run.

    python bench/run_all.py [--protocol] [--hostile] [--crowd]

--protocol also times the paper's full 600-case comparison (EPF, FEPF1, FEPF2 on 2 workers;
about 5 minutes here), by running `python -m fepf_pymunk compare --paper` into a fresh
temporary folder. --crowd also flies bench_crowd.py (the 1,000-UAV antipodal circle, FEPF1
with the filter against ORCA; about 4 minutes).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = ["bench_flight.py", "bench_fuzzy.py", "bench_loop.py", "bench_fepf.py", "bench_orca.py", "bench_ga.py",
           "bench_render.py", "bench_disturbance.py", "bench_structure.py", "bench_routes.py", "bench_shield.py",
           "bench_env.py", "bench_html.py", "bench_tracking.py"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run every bench/ script and print its figures beside their references.")
    ap.add_argument("--protocol", action="store_true", help="also time the paper's 600-case comparison (~5 min)")
    ap.add_argument("--hostile", action="store_true", help="also run bench_hostile.py (hostile inputs, ~10 min)")
    ap.add_argument("--crowd", action="store_true", help="also run bench_crowd.py (the 1,000-UAV circle, ~4 min)")
    args = ap.parse_args(argv)
    failed = 0
    for script in SCRIPTS + (["bench_hostile.py"] if args.hostile else []) + (["bench_crowd.py"] if args.crowd else []):
        print(f"\n=== {script}", flush=True)
        failed += subprocess.run([sys.executable, str(HERE / script)]).returncode != 0
    if args.protocol:
        print("\n=== the paper's 600-case protocol (compare --paper, 2 workers)", flush=True)
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            rc = subprocess.run([sys.executable, "-m", "fepf_pymunk", "compare", "--paper", "--workers", "2",
                                 "--quiet", "--out", out]).returncode
            minutes = (time.perf_counter() - t0) / 60
        failed += rc != 0
        print(f"{'600 cases x EPF, FEPF1, FEPF2 (1,800 flights)':<48} {minutes:7.2f} min   target 10 min   "
              f"ratio {minutes / 10:5.2f}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
