"""Hostile inputs at scale: many generated world files and command lines through the
command line, counted by outcome (tests/hostile.py defines the contract and the outcomes).

    python bench/bench_hostile.py [--examples 400] [--time-bound 30] [--json OUT.json]

The examples are derandomised: the same code sees the same examples in the same order, so
two checkouts can be compared (``PYTHONPATH=/path/to/old/checkout python bench/bench_hostile.py``
counts an older version: the harness is this file's, the code under test the old one's).
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402

import hostile  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=400)
    ap.add_argument("--time-bound", type=float, default=30.0, help="seconds an example may take")
    ap.add_argument("--json", metavar="OUT.json", help="write every example and its outcome")
    ap.add_argument("--show", type=int, default=40, help="print this many non-clean examples")
    args = ap.parse_args(argv)
    import fepf_pymunk
    print(f"code under test: {Path(fepf_pymunk.__file__).parent}")
    records = []
    digest = hashlib.sha256()
    root = Path(tempfile.mkdtemp(prefix="hostile-"))

    @settings(max_examples=args.examples, derandomize=True, database=None, deadline=None,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(hostile.example())
    def one(ex):
        digest.update(ex.describe().encode())
        res = hostile.execute(ex, root / f"{len(records):05d}", args.time_bound)
        records.append((ex, res))
        if len(records) % 25 == 0:
            print(f"  {len(records)} examples", file=sys.stderr, flush=True)

    one()
    counts = collections.Counter(r.outcome for _, r in records)
    print(f"{len(records)} examples (digest {digest.hexdigest()[:12]}), {sum(r.seconds for _, r in records):.0f} s")
    for outcome in hostile.OUTCOMES:
        print(f"  {outcome:>12}: {counts.get(outcome, 0)}")
    shown = 0
    for ex, r in records:
        if r.outcome in ("clean error", "correct run") or shown >= args.show:
            continue
        shown += 1
        print(f"- {r.outcome}: {ex.describe()[:160]}\n    {r.detail[:200]}")
    if args.json:
        Path(args.json).write_text(json.dumps([{"example": ex.describe(), "outcome": r.outcome, "status": r.status,
                                                "detail": r.detail, "seconds": round(r.seconds, 2)}
                                               for ex, r in records], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
