"""The back end's independent items on several cores: each keyframe (decode, deskew, voxelise, Scan Context,
registration cloud) and each loop check (ICP) is one job for a pool of worker processes; results come back in
submission order, so the output is the serial run's. Processes, not threads: most of a keyframe's time is numpy
and Open3D calls too short to release the GIL for long, and 2 threads ran a 60 s capture's keyframes no faster
(docs/benchmarks.md, SLAM).

The workers are forked from a fork server that imported the back end and never ran Open3D: a fork of the main
process after Open3D's OpenMP threads ran could hang (GNU OpenMP is not fork-safe). They run Open3D on one
thread each: the pool already fills the cores, and OpenMP threads spin-waiting on a busy core slow everything.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor

MAX_WORKERS = 4
_state: dict = {}


def default_workers() -> int:
    """The machine's CPU count (those this process may run on), 2 to MAX_WORKERS."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_WORKERS))


def start_server() -> None:
    """Starts the fork server now, without waiting: its imports (Open3D alone takes 2-3 s) then overlap with
    what this process does before the first pool."""
    _context()


def _context():
    """The fork server, started once per process with one OpenMP thread in its environment (and so its forks')."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([__name__, "hisc4d.slam.pipeline"])
    before = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        if before is None:
            del os.environ["OMP_NUM_THREADS"]
        else:
            os.environ["OMP_NUM_THREADS"] = before
    return ctx


def _init(setup: Callable, args: tuple) -> None:
    _state["job"] = setup(*args)


def _run(item):
    t0 = time.process_time()
    result = _state["job"](item)
    return result, time.process_time() - t0


_worker_cpu = [0.0]


def worker_cpu_seconds() -> float:
    """CPU seconds the jobs took in worker processes so far (a worker's rusage reaches the fork server, not
    this process)."""
    return _worker_cpu[0]


def _collect(future: Future):
    result, cpu = future.result()
    _worker_cpu[0] += cpu
    return result


class Pool:
    """`map_ordered(items)` runs `setup(*setup_args)(item)` for each item, in `workers` processes (1: in this
    process, today's serial path), yielding results in the items' order."""

    def __init__(self, workers: int, setup: Callable, setup_args: tuple = ()):
        self.workers, self.setup, self.setup_args = workers, setup, setup_args
        self._executor: ProcessPoolExecutor | None = None

    def __enter__(self):
        if self.workers > 1:
            self._executor = ProcessPoolExecutor(self.workers, mp_context=_context(), initializer=_init,
                                                 initargs=(self.setup, self.setup_args))
        return self

    def __exit__(self, *exc):
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)

    def map_ordered(self, items: Iterable, ahead: int | None = None) -> Iterator:
        """Results in order; at most `ahead` (default 2 per worker) items in flight, so that a producer reading a
        capture stays only that far ahead of the workers."""
        if self._executor is None:
            job = self.setup(*self.setup_args)
            yield from (job(item) for item in items)
            return
        ahead = ahead or 2 * self.workers
        pending: deque[Future] = deque()
        for item in items:
            pending.append(self._executor.submit(_run, item))
            while len(pending) >= ahead:
                yield _collect(pending.popleft())
        while pending:
            yield _collect(pending.popleft())
