"""Pluggable maps for the GA's evaluations: in-process, worker processes, or a Dask cluster.

Every map returns results in the order of its inputs, and evaluations are pure functions
of their task, so the GA's result does not depend on which map runs them.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable

PR_SET_PDEATHSIG = 1          # linux/prctl.h
PARENT_POLL_S = 1.0           # [s] how often a worker checks that its parent still lives (other systems)


def die_with_parent(parent: int) -> None:
    """Worker initializer: end this process when the process that started it ends, even by
    SIGKILL (a killed GA or compare must not leave workers behind). On Linux the kernel
    sends SIGKILL (prctl PR_SET_PDEATHSIG); elsewhere a daemon thread polls the parent."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # it died before the line above ran
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="die-with-parent").start()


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
        self.pool = ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent, initargs=(os.getpid(),))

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
    """The map for ``workers`` processes (None: one per core; fewer than 1 is refused)."""
    if dask_scheduler:
        return DaskMap(dask_scheduler)
    if workers is not None and workers < 1:
        raise ValueError(f"must be at least 1 worker process, got {workers}")
    workers = workers or os.cpu_count() or 1
    return SerialMap() if workers == 1 else ProcessMap(workers)
