"""Where runs execute: in this process, in local worker processes, or on Ray.

Every run is independent and seeded (``SeedSequence(seed, spawn_key=(run,))``), so the
executor only decides where a job ``(config, run, seed)`` runs and yields its row as
it finishes; results do not depend on it. Each worker process builds a task (and its
MuJoCo model) once and compiles the learning loop once, before timing any run.
"""

from __future__ import annotations

import dataclasses
import signal
from multiprocessing import get_context

from bqlmj.config import Config

EXECUTORS = ("local", "ray")
_TASKS: dict = {}


def run_one(cfg: Config, run: int, seed: int, curve: bool = False, tag=None) -> dict:
    """One run with the process's cached task; the row of runs.csv (with the learning
    curve if asked, and ``tag`` if given: the caller's name for the job)."""
    from bqlmj.protocols import make_task, run as run_protocol, task_key

    key = task_key(cfg)
    if key not in _TASKS:
        _TASKS[key] = make_task(*key)
        # Compile (or load from numba's cache) before any run is timed.
        run_protocol(dataclasses.replace(cfg, episodes=1, max_steps=2, test_episodes=1), 0, 0, _TASKS[key])
    row = {"method": cfg.method, "run": run, "seed": seed, **run_protocol(cfg, run, seed, _TASKS[key], curve=curve)}
    if tag is not None:
        row["tag"] = tag
    return row


def _run_job(job) -> dict:
    return run_one(*job)


def _worker_init():
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process decides when to stop


class Executor:
    """``with Executor(workers) as ex: for row in ex.imap(jobs): ...``; rows come as runs finish.

    Leaving the block (normally, or by Ctrl-C / SIGTERM / an error) stops every worker.
    """

    def __init__(self, workers: int = 1, kind: str = "local", ray_address: str | None = None):
        if kind not in EXECUTORS:
            raise ValueError(f"unknown executor {kind!r}; choose from {', '.join(EXECUTORS)}")
        self.workers, self.kind, self.ray_address = workers, kind, ray_address
        self.pool = None
        self.ray = None

    def __enter__(self):
        if self.kind == "ray":
            from bqlmj import ray_executor

            self.ray = ray_executor.RayRunner(self.workers, self.ray_address)
        elif self.workers > 1:
            self.pool = get_context("spawn").Pool(self.workers, initializer=_worker_init)
        return self

    def imap(self, jobs):
        if self.ray is not None:
            return self.ray.imap(jobs)
        if self.pool is not None:
            return self.pool.imap_unordered(_run_job, jobs)
        return map(_run_job, jobs)

    def __exit__(self, *exc):
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not break the clean-up
        try:
            if self.pool is not None:
                self.pool.terminate()
                self.pool.join()
            if self.ray is not None:
                self.ray.close()
        finally:
            signal.signal(signal.SIGINT, old)
        return False
