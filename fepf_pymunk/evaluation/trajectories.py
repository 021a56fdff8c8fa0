"""A flight's trajectories and events out, for other people's tools (``run --trajectory``,
``--events``): CSV always, Parquet through pyarrow (the ``parquet`` extra). Written
atomically; the targets are checked before the flight (``check_targets``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fepf_pymunk.util import atomic
from fepf_pymunk.util.errors import InputError

if TYPE_CHECKING:
    from fepf_pymunk.simulation.flight import Flight

TRAJECTORY_SUFFIXES = (".csv", ".parquet")
EVENT_COLUMNS = ("kind", "time", "uav", "other", "x", "y")


def check_targets(trajectory: str | None, events: str | None) -> None:
    """--trajectory FILE.csv|FILE.parquet and --events FILE.csv, before anything flies."""
    atomic.check_target(trajectory, "--trajectory", suffixes=TRAJECTORY_SUFFIXES)
    atomic.check_target(events, "--events", suffixes=(".csv",))
    if trajectory is not None and Path(trajectory).suffix.lower() == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InputError(trajectory, "--trajectory", "Parquet needs pyarrow: pip install -e '.[parquet]' "
                                                         "(or name the file *.csv)") from None


def write_trajectory(flight: "Flight", path: str | Path) -> int:
    """``Flight.trajectory()`` into ``path`` (.csv or .parquet); returns the rows."""
    cols = flight.trajectory()
    rows = len(cols["time"])
    if Path(path).suffix.lower() == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        table = pa.table({k: (v.astype(str) if v.dtype.kind in "UO" else v) for k, v in cols.items()})
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        atomic.write_bytes(path, sink.getvalue().to_pybytes())
        return rows
    cols = dict(cols, uav=np.array([_quoted(u) for u in cols["uav"]]))
    strings = [np.char.mod("%.17g", v) if v.dtype.kind == "f" else v.astype(int).astype(str) if v.dtype == bool
               else v.astype(str) for v in cols.values()]   # %.17g: every float back bit for bit
    lines = [",".join(cols)] + [",".join(row) for row in zip(*strings)]
    atomic.write_text(path, "\n".join(lines) + "\n")
    return rows


def _quoted(name: str) -> str:
    """A UAV's name as one CSV field (quoted where it holds a comma or a quote)."""
    return '"' + name.replace('"', '""') + '"' if any(c in name for c in ',"\n') else name


def write_events(flight: "Flight", path: str | Path) -> int:
    """``Flight.events()`` into ``path`` (CSV); returns the rows."""
    events = flight.events()
    atomic.write_csv(path, events, EVENT_COLUMNS)
    return len(events)


__all__ = ["EVENT_COLUMNS", "TRAJECTORY_SUFFIXES", "check_targets", "write_events", "write_trajectory"]
