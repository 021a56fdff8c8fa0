"""Pluggable maps for the GA's evaluations: in-process, worker processes, or a Dask cluster.

Every map returns results in the order of its inputs, and evaluations are pure functions
of their task, so the GA's result does not depend on which map runs them.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable


class SerialMap:
    name = "serial"

    def __call__(self, fn: Callable, items: Iterable) -> list:
        return [fn(x) for x in items]

    def close(self) -> None:
        pass


class ProcessMap:
    """A pool of worker processes, kept for the whole run."""

    def __init__(self, workers: int):
        self.name = f"{workers} worker processes"
        self.pool = ProcessPoolExecutor(max_workers=workers)

    def __call__(self, fn: Callable, items: Iterable) -> list:
        return list(self.pool.map(fn, items))

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)


class DaskMap:
    """Evaluations on a dask.distributed cluster (the optional `dask` extra)."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise RuntimeError("--dask-scheduler needs the dask extra: pip install -e '.[dask]'") from exc
        self.name = f"dask cluster at {address}"
        self.client = Client(address, timeout=30)

    def __call__(self, fn: Callable, items: Iterable) -> list:
        futures = self.client.map(fn, list(items), pure=False)
        return self.client.gather(futures)

    def close(self) -> None:
        self.client.close()


def make_map(workers: int | None = None, dask_scheduler: str | None = None):
    if dask_scheduler:
        return DaskMap(dask_scheduler)
    workers = workers or os.cpu_count() or 1
    return SerialMap() if workers == 1 else ProcessMap(workers)
