"""Runs on Ray: ``--executor ray`` (and ``--ray-address`` to join a cluster).

Each run is one Ray task (``run_one`` of ``bqlmj.executor``) that returns its row;
rows stream back in the order runs finish (``ray.wait``), so progress, per-run writes,
interruption and ``--resume`` behave as with local processes, and the rows are the
local executor's bit for bit (the same function, seeds and configuration).

Compiled code: Ray reuses its worker processes across tasks, and a worker keeps
``bqlmj.executor``'s module-level task cache and numba's compiled functions, so each
worker compiles the loop once (and loads the leaf functions from numba's disk cache).
A task that fails (an exception, or its worker dying) is retried once; a second
failure is raised with the run's method, index and seed.
"""

from __future__ import annotations

import os
import subprocess
import sys
from typing import Any, Iterable, Iterator


def require() -> Any:
    """Import Ray or raise ValueError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'bqlmj[ray]'") from None
    return ray


_remote = None


def _remote_run():
    global _remote
    if _remote is None:
        ray = require()
        from bqlmj.executor import run_one

        _remote = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=True)(run_one)
    return _remote


class RayRunner:
    def __init__(self, workers: int, address: str | None = None) -> None:
        self.ray: Any = require()  # the ray module
        self.started: bool = not self.ray.is_initialized()  # this process started Ray (and stops it)
        if self.started:
            if address:
                _probe(address)
            try:
                if address:
                    self.ray.init(address=address, log_to_driver=False)
                else:  # a local instance with `workers` CPUs, shut down when the sweep ends
                    self.ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError, TimeoutError) as e:
                where = f"the Ray cluster at {address}" if address else "a local Ray instance"
                raise ValueError(f"cannot start or join {where}: {str(e).splitlines()[0] if str(e) else e}") from None
        self.pending: list[Any] = []
        self.watchdog = _watchdog() if self.started and not address else None

    def imap(self, jobs: Iterable[Any], window: int) -> Iterator[dict[str, Any] | None]:
        """Rows as tasks finish, at most ``window`` tasks submitted ahead; ``None`` when
        none finished for 0.1 s (so that the caller's loop stays responsive)."""
        remote = _remote_run()
        jobs = iter(jobs)
        refs: dict[str, Any] = {}
        exhausted = False
        while True:
            while not exhausted and len(refs) < window:
                job = next(jobs, None)
                if job is None:
                    exhausted = True
                    break
                refs[remote.remote(*job)] = job
            self.pending = list(refs)
            if not refs:
                return
            done, _ = self.ray.wait(self.pending, num_returns=1, timeout=0.1)
            if not done:
                yield None
                continue
            for ref in done:
                job = refs.pop(ref)
                self.pending = list(refs)
                try:
                    row = self.ray.get(ref)
                except self.ray.exceptions.RayError as e:
                    cfg, run, seed = job[:3]
                    cause = e.cause if isinstance(e, self.ray.exceptions.RayTaskError) and e.cause else e
                    raise RuntimeError(
                        f"{cfg.method} run {run} (seed {seed}) failed twice on Ray: "
                        f"{str(cause).splitlines()[-1] if str(cause) else type(cause).__name__}"
                    ) from None
                yield row

    def close(self) -> None:
        # A local instance of ours goes down with its workers at shutdown. Cancelling first
        # races Ray's own bookkeeping of a task that finishes meanwhile, which aborts the
        # driver ("Check failed: ... Tried to complete task that was not pending", ray-project/ray
        # PR 54798): only tasks on a joined cluster, which outlive us, are cancelled.
        if not (self.started and self.watchdog is not None):
            for ref in self.pending:
                self.ray.cancel(ref, force=True)
        self.pending = []
        if self.started:
            self.ray.shutdown()
        if self.watchdog is not None:
            try:
                self.watchdog.communicate("done\n", timeout=5)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                self.watchdog.kill()
            self.watchdog = None


def _probe(address: str, timeout: float = 3.0) -> None:
    """Fail fast on a cluster address nothing listens at (Ray itself retries for minutes)."""
    import socket

    hostport = address.removeprefix("ray://")
    if address == "auto" or ":" not in hostport:
        return
    host, _, port = hostport.rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except (OSError, ValueError) as e:
        raise ValueError(
            f"cannot start or join the Ray cluster at {address}: nothing answers there "
            f"({getattr(e, 'strerror', None) or e})"
        ) from None


def _watchdog():
    """A process that kills Ray's local instance if this driver dies without closing it."""
    return subprocess.Popen(
        [sys.executable, "-m", "bqlmj._watchdog", str(os.getpid())],
        stdin=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
