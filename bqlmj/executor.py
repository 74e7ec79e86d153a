"""Where runs execute: in a thread of this process, in local worker processes, or on Ray.

Every run is independent and seeded (``SeedSequence(seed, spawn_key=(run,))``), so the
executor only decides where a job ``(config, run, seed)`` runs and yields its row as
it finishes; results do not depend on it. Each worker builds a task (and its MuJoCo
model) once and compiles (or loads from numba's cache) the learning loop once, before
timing any run.

- Jobs are taken from their iterable lazily, a bounded window ahead of the finished
  ones: a sweep of 10^6 runs holds a few hundred jobs in memory, not 10^6.
- Tiny runs are sent to the workers in chunks (``chunksize``), so the per-run cost of
  the inter-process traffic stays small beside the run.
- ``imap(jobs, idle=True)`` also yields ``None`` whenever no row came for 0.1 s, so the
  caller's loop never blocks long (its signal checks stay prompt).
- Local workers start only when the work is worth them: the first runs execute in this
  process, and the pool is started for the rest once ``SOLO_S`` (1 s) has passed since the
  first finished (which loaded the kernels) and jobs remain. Starting a worker costs about
  as much (it imports bqlmj and loads its kernels), so a sweep of a second ends sooner
  without one.
- Local workers die with the process that started them (``PR_SET_PDEATHSIG``), even
  after ``kill -9``; in-process runs (one worker) execute in a thread, and leaving the
  block sets the stop flag that the compiled loops poll, so they end within
  milliseconds whatever their episode length.
"""

from __future__ import annotations

import ctypes
import importlib
import itertools
import math
import os
import queue
import signal
import threading
import time
from multiprocessing import TimeoutError as PoolTimeout
from multiprocessing import get_context
from typing import Any, Callable, Iterable, Iterator, Literal

from bqlmj.config import Config

# Executors beyond this machine are plug-ins, named here by the module and class that run jobs
# there (``RayRunner(workers, address)`` with ``imap``, ``close``), loaded when chosen: they import
# this module's ``run_one``, never the other way.
REMOTE = {"ray": "bqlmj.ray_executor:RayRunner"}
EXECUTORS = ("local", *REMOTE)
# What a run that failed raises through ``imap``: an error of its own (a non-finite temperature),
# or on Ray a run that failed twice (``RuntimeError`` naming its method, index and seed). A sweep
# or campaign stops on these with one line; its finished runs are kept for --resume.
RUN_FAULTS = (ArithmeticError, RuntimeError)
POLL_S = 0.1
SOLO_S = 1.0  # s of runs in this process before local workers are started for the rest
_TASKS: dict[Any, Any] = {}
_END = object()
_WARM: set[Any] = set()
_PR_SET_PDEATHSIG = 1
# Learning episodes done so far by the run each worker is executing, one slot per worker
# (shared memory for a pool; a list for the in-process runner): the progress bar's
# "running" count, updated by the protocol after each compiled chunk.
_PROGRESS: list[Any] = [0]
_SLOT = 0


def _report(episodes: int) -> None:
    _PROGRESS[_SLOT] = episodes


def run_one(cfg: Config, run: int, seed: int, curve: bool = False, tag: Any = None) -> dict[str, Any]:
    """One run with the process's cached task; the row of runs.csv (with the learning
    curve if asked, and ``tag`` if given: the caller's name for the job)."""
    from bqlmj.learner import make_task, task_key
    from bqlmj.learner import run as run_protocol

    key = task_key(cfg)
    if key not in _TASKS:
        _TASKS[key] = make_task(cfg)
    if (key, cfg.method) not in _WARM:  # compile (or load) the method's kernel before any run is timed
        run_protocol(cfg.replace(episodes=1, max_steps=2, test_episodes=1), 0, 0, _TASKS[key])
        _WARM.add((key, cfg.method))
    try:
        result = run_protocol(cfg, run, seed, _TASKS[key], curve=curve, progress=_report)
    finally:
        _report(0)
    row = {"method": cfg.method, "run": run, "seed": seed, **result}
    if tag is not None:
        row["tag"] = tag
    return row


def _run_job(job) -> dict[str, Any]:
    return run_one(*job)


def _run_chunk(jobs: list[Any]) -> list[dict[str, Any]]:
    return [run_one(*job) for job in jobs]


def _chunks(jobs, size: int):
    chunk = []
    for job in jobs:
        chunk.append(job)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def _worker_init(parent: int, progress=None):
    global _PROGRESS, _SLOT
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process decides when to stop
    if progress is not None:  # pool workers are numbered from 1 (a replacement gets the next number)
        import multiprocessing

        _PROGRESS, _SLOT = progress, (multiprocessing.current_process()._identity[0] - 1) % len(progress)
    try:  # die with the parent, however it dies
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the parent's clean-up still terminates workers
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def cpus() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class _Window:
    """Hands out jobs from an iterable at most ``size`` ahead of the finished ones."""

    def __init__(self, jobs, size: int):
        self.jobs, self.free, self.closed = iter(jobs), threading.Semaphore(size), False

    def __iter__(self):
        for job in self.jobs:
            while not self.free.acquire(timeout=POLL_S):
                if self.closed:
                    return
            if self.closed:
                return
            yield job

    def done(self, n: int = 1):
        for _ in range(n):
            self.free.release()


class Executor:
    """``with Executor(workers) as ex: for row in ex.imap(jobs): ...``; rows come as runs finish.

    Leaving the block (normally, or by Ctrl-C / SIGTERM / an error) stops every worker.
    """

    def __init__(
        self, workers: int = 1, kind: str = "local", ray_address: str | None = None, chunksize: int = 1
    ) -> None:
        if kind not in EXECUTORS:
            raise ValueError(f"unknown executor {kind!r}; choose from {', '.join(EXECUTORS)}")
        self.workers: int = workers
        self.kind: str = kind
        self.ray_address: str | None = ray_address
        self.chunksize: int = max(1, chunksize)
        self.pool: Any = None  # the process pool (local, workers > 1)
        self.ray: Any = None  # the remote executor (bqlmj.ray_executor)
        self.window: Any = None
        self.thread: threading.Thread | None = None  # the one worker thread (local, workers = 1)

    def __enter__(self) -> Executor:
        if self.kind in REMOTE:
            module, name = REMOTE[self.kind].split(":")
            self.ray = getattr(importlib.import_module(module), name)(self.workers, self.ray_address)
        return self

    def _start_pool(self):
        ctx = get_context("spawn")
        self.progress_slots: Any = ctx.Array("q", self.workers, lock=False)  # shared memory, no lock to leak
        # the workers ask for their death signal at their first import (bqlmj/__init__.py), not
        # seconds later in the initializer: the variable names this process to them only
        os.environ["BQLMJ_POOL_PARENT"] = str(os.getpid())
        try:
            self.pool = ctx.Pool(self.workers, initializer=_worker_init, initargs=(os.getpid(), self.progress_slots))
        finally:
            del os.environ["BQLMJ_POOL_PARENT"]

    def running_episodes(self) -> int:
        """Learning episodes done so far by the runs executing now (0 on Ray: not reported)."""
        if self.ray is not None:
            return 0
        return int(sum(self.progress_slots)) if self.pool is not None else int(_PROGRESS[0])

    def imap(self, jobs: Iterable[Any], idle: bool = False) -> Iterator[dict[str, Any] | None]:
        """Rows as runs finish; with ``idle``, ``None`` whenever none came for POLL_S seconds."""
        if self.ray is not None:
            rows = self.ray.imap(jobs, window=4 * self.workers)
        elif self.workers > 1:
            rows = self._solo_then_pool(jobs)
        else:
            rows = self._thread_rows(jobs)
        return rows if idle else (r for r in rows if r is not None)

    def _solo_then_pool(self, jobs):
        """The jobs in this process until SOLO_S has passed since the first finished (which
        loaded the kernels), then the rest on the pool."""
        jobs = iter(jobs)
        end = [math.inf]

        def solo():  # the clock is read before a job is taken, so none is lost at the hand-over
            while time.monotonic() < end[0]:
                job = next(jobs, _END)
                if job is _END:
                    return
                yield job

        for row in self._thread_rows(solo()):
            if row is not None and end[0] == math.inf:
                end[0] = time.monotonic() + SOLO_S
            yield row
        first = next(jobs, _END)
        if first is _END:
            return
        if self.pool is None:
            self._start_pool()
        yield from self._pool_rows(itertools.chain([first], jobs))

    def _pool_rows(self, jobs):
        self.window = _Window(_chunks(jobs, self.chunksize), 4 * self.workers)
        it = self.pool.imap_unordered(_run_chunk, self.window)
        while True:
            try:
                rows = it.next(timeout=POLL_S)
            except PoolTimeout:
                yield None
                continue
            except StopIteration:
                return
            self.window.done()
            yield from rows

    def _thread_rows(self, jobs):
        """In this process, in a thread: the compiled loops release the GIL, so the main
        thread keeps taking signals while a run executes."""
        out: queue.Queue = queue.Queue()

        def work():
            try:
                for job in jobs:
                    out.put(("row", _run_job(job)))
                    if self.stopping:
                        return
            except BaseException as e:  # noqa: BLE001 -- handed to the caller's thread
                out.put(("error", e))
            finally:
                out.put(("end", None))

        self.stopping = False
        _clear_stop()
        self.thread = threading.Thread(target=work, name="bqlmj-runs", daemon=True)
        self.thread.start()
        while True:
            try:
                kind, value = out.get(timeout=POLL_S)
            except queue.Empty:
                yield None
                continue
            if kind == "end":
                return
            if kind == "error":
                raise value
            yield value

    def __exit__(self, *exc: object) -> Literal[False]:
        """Stop every worker (idempotent)."""
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not break the clean-up
        try:
            if self.window is not None:
                self.window.closed = True
            if self.pool is not None:
                self.pool.terminate()
                self.pool.join()
            if self.thread is not None:
                _stop_thread(self.thread, self)
            if self.ray is not None:
                self.ray.close()
        finally:
            self.pool = self.thread = self.ray = self.window = None
            signal.signal(signal.SIGINT, old)
        return False


_STALE: list[threading.Thread] = []  # stopped threads still compiling (they stop at their first poll)


def _stop_thread(thread: threading.Thread, owner: Any = None, wait: float = 0.2) -> None:
    """Stop the runs of ``thread``: a compiled loop ends at its next poll (milliseconds);
    a thread still compiling (numba cannot be interrupted) is left to stop at its first
    poll, and the stop flag stays up until then."""
    from bqlmj.kernel import STOP

    if owner is not None:
        owner.stopping = True
    STOP[0] = 1
    thread.join(wait)
    if thread.is_alive():
        _STALE.append(thread)
    elif not _STALE:
        STOP[0] = 0


def _clear_stop() -> None:
    from bqlmj.kernel import STOP

    STOP[0] = 1
    while _STALE:
        _STALE.pop().join()
    STOP[0] = 0


def run_in_thread(fn: Callable[..., Any], check: Callable[[], None], *args: Any) -> Any:
    """``fn(*args)`` in a thread, while this (main) thread calls ``check()`` every POLL_S
    seconds; if ``check`` raises, the thread's runs are stopped and the exception goes on."""
    result: dict[str, Any] = {}

    def work():
        try:
            result["value"] = fn(*args)
        except BaseException as e:  # noqa: BLE001 -- handed to the caller's thread
            result["error"] = e

    _clear_stop()
    thread = threading.Thread(target=work, name="bqlmj-" + getattr(fn, "__name__", "work"), daemon=True)
    thread.start()
    try:
        while thread.is_alive():
            thread.join(POLL_S)
            check()
    except BaseException:
        _stop_thread(thread, wait=5.0)  # time for the work's own clean-up (a recording's footer)
        raise
    if "error" in result:
        raise result["error"]
    return result.get("value")
