"""Where a sweep's tasks run: a local process pool or a Dask cluster, behind one small interface
(``submit``, ``as_completed``, ``close``)."""
from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import time

from tiltctl.app.sweep.flights import run_batch

# One BLAS/OpenMP thread per worker process: with workers = cores, more threads only oversubscribe
# the cores (measured here: about +40 % CPU per run with 2 workers on 2 cores at numpy's default).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _warm(spec: dict) -> int:
    run_batch({**spec, "seeds": [99_999], "duration": 0.01})
    time.sleep(0.3)          # stay busy, so that the next warm-up task goes to another worker
    return os.getpid()


class _LocalPool:
    def __init__(self, workers: int):
        # spawn: workers start clean (no inherited torch / OpenMP threads from the parent)
        self.ex = concurrent.futures.ProcessPoolExecutor(max_workers=workers,
                                                         mp_context=multiprocessing.get_context("spawn"))
        self.workers = workers

    def submit(self, fn, arg):
        # worker processes are spawned inside submit(): they inherit the environment of that moment
        saved = {k: os.environ.get(k) for k in WORKER_ENV}
        for k, v in WORKER_ENV.items():
            os.environ.setdefault(k, v)
        try:
            return self.ex.submit(fn, arg)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)

    def warm_up(self, spec: dict) -> None:
        """Start every worker and load the compiled functions (a tiny run) before timing."""
        seen: set = set()
        for _ in range(20):
            futs = [self.submit(_warm, spec) for _ in range(self.workers)]
            seen |= {f.result() for f in futs}
            if len(seen) >= self.workers:
                return

    def as_completed(self, futures):
        return concurrent.futures.as_completed(futures)

    def close(self, cancel: bool = False):
        self.ex.shutdown(wait=not cancel, cancel_futures=cancel)


class InlineExecutor:
    """The tasks run in this process, one after the other, at submit (for a caller that is itself a
    worker process: reproduce's parts)."""

    workers = 1

    def submit(self, fn, arg):
        f = concurrent.futures.Future()
        f.set_result(fn(arg))
        return f

    def as_completed(self, futures):
        return iter(futures)

    def close(self, cancel: bool = False):
        pass


class _DaskPool:
    def __init__(self, scheduler: str):
        try:
            from distributed import Client
        except ImportError as e:
            raise ValueError("--scheduler: the 'distributed' package is not installed") from e
        try:
            self.client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise ValueError(f"--scheduler: cannot connect to {scheduler!r}: {e}") from e
        try:
            self.client.wait_for_workers(1, timeout=60)
        except (OSError, TimeoutError) as e:
            self.client.close()
            raise ValueError(f"--scheduler: {scheduler!r} has no workers (waited 60 s)") from e
        self.workers = max(1, sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values()))

    def submit(self, fn, arg):
        return self.client.submit(fn, arg, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed
        return as_completed(futures)

    def close(self, cancel: bool = False):
        self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    if scheduler:
        if not str(scheduler).startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
            raise ValueError(f"--scheduler: expected an address like tcp://HOST:8786, found {scheduler!r}")
        return _DaskPool(scheduler)
    if workers is not None and workers < 1:
        raise ValueError(f"--workers: expected at least 1, found {workers}")
    return _LocalPool(workers or os.cpu_count() or 1)
