"""Running a sweep: every (method, run) of an ``Options``, into a results folder.

``run(opts)`` opens and locks the folder (or resumes one), starts the executor, runs what
is not finished yet, appends each row as it arrives, records the first runs to Rerun and
writes the summary; it returns an ``Outcome`` for the command line to report. Bad input
that only shows here (an unusable folder, a Ray address that does not answer, a resume
of another configuration) raises ``ValueError`` before any file is written.
"""

from __future__ import annotations

import errno
import os
import platform
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from bqlmj.config import Config
from bqlmj.executor import RUN_FAULTS, Executor, cpus, run_in_thread
from bqlmj.results import ResultsFolder, labels, open_folder, result_columns, resumed_rows, same_metrics, write_summary

if TYPE_CHECKING:
    from bqlmj.record import Recording
    from bqlmj.tasks import TaskSpec

EXIT_FAULT, EXIT_SIGINT, EXIT_SIGTERM = 1, 130, 143


FLUSH_TIMEOUT = 10.0  # s: how long the end of a run waits for a --connect or --serve viewer


@dataclass(frozen=True)
class Options:
    """One sweep, as the command line resolved it: its configurations, one per method, share the
    task, physics, variant and preset (read from them: ``opts.spec``, ``opts.task``, ...)."""

    configs: tuple[Config, ...]  # one per method, in order
    runs: int  # per method
    seed: int
    out: Path
    resume: bool = False  # ``out`` holds an interrupted sweep of the same configuration
    force: bool = False  # overwrite results already in ``out``
    workers: int = 1
    executor: str = "local"
    ray_address: str | None = None
    record: bool = True
    record_runs: int = 1
    record_every: int | None = None  # None: the task's default
    connect: str | None = None  # also stream the recording to the viewer at this gRPC URL
    serve: tuple[int, int] | None = None  # also serve it: (gRPC port, web viewer port)
    serve_for: float | None = None  # after the run, keep serving this long (None: until Ctrl-C)
    command: tuple[str, ...] = ()  # argv, for the summary

    def __post_init__(self) -> None:
        shared = {(c.task, c.physics, c.variant, c.preset) for c in self.configs}
        if len(shared) != 1:
            raise ValueError("a sweep's configurations must share one task, physics, variant and preset")

    @property
    def spec(self) -> TaskSpec:
        """The task's spec (``tasks.TaskSpec``)."""
        return self.configs[0].spec

    @property
    def task(self) -> str:
        return self.configs[0].task

    @property
    def preset(self) -> str:
        return self.configs[0].preset


@dataclass
class Outcome:
    status: int  # 0, EXIT_FAULT, EXIT_SIGINT or EXIT_SIGTERM
    message: str | None
    out: Path
    rows: list[dict[str, Any]]
    total: int
    metrics: tuple[str, ...]


def workers_for(opts: Options) -> int:
    """Local workers are capped at the CPUs this process may use and the number of runs."""
    if opts.executor == "ray":
        return opts.workers
    return min(opts.workers, cpus(), len(opts.configs) * opts.runs)


_SERVED: list[str] = []  # the gRPC URL of this process's --serve server


def run(opts: Options) -> Outcome:
    doc = base_document(opts)
    if opts.serve and opts.record and not _SERVED:  # up before the runs: a busy port is said at once
        from bqlmj.record import serve

        url, viewer = serve(*opts.serve)
        _SERVED.append(url)
        print(
            f"bqlmj.train: watch at {viewer} (web viewer: learning curves as the runs finish, then the "
            f"recorded episodes) or with: rerun {url}",
            flush=True,
        )
    ex = Executor(
        workers_for(opts),
        opts.executor,
        opts.ray_address,
        chunksize=chunk_size(opts.configs, opts.runs, workers_for(opts)),
    )
    ex.__enter__()  # Ray's address is checked here, before any file is written
    try:
        folder = open_folder(opts.out, opts.force, opts.resume)
        try:
            done = resumed_rows(opts.out, doc, opts.spec) if opts.resume else []
        except ValueError:
            folder.close()
            raise
        try:
            return _sweep(opts, opts.out, doc, done, folder, ex)
        finally:
            folder.close()
    finally:
        ex.__exit__(None, None, None)


def hold(opts: Options) -> None:
    """After the run, keep --serve's viewer up: for --serve-for seconds, or until Ctrl-C."""
    if not _SERVED:
        return
    how = f"for {opts.serve_for:g} s" if opts.serve_for is not None else "until Ctrl-C"
    print(f"bqlmj.train: serving the recording {how}", file=sys.stderr, flush=True)
    end = time.monotonic() + (opts.serve_for if opts.serve_for is not None else float("inf"))
    try:
        while time.monotonic() < end:
            time.sleep(min(0.5, max(0.0, end - time.monotonic())))
    except KeyboardInterrupt:
        pass


def base_document(opts: Options) -> dict[str, Any]:
    return {
        "task": opts.task,
        "runs": opts.runs,
        "seed": opts.seed,
        "physics": opts.configs[0].physics,
        "preset": opts.preset,
        "variant": variant_document(opts.configs[0]),
        "command": ["python", "-m", "bqlmj.train", *opts.command],
        "seeds": "run k of every method: numpy SeedSequence(seed, spawn_key=(k,))",
        "config": {c.method: c.to_dict() for c in opts.configs},
        "models": model_hashes(opts.configs),
        "versions": versions(),
        "commit": commit(),
    }


def commit() -> str | None:
    """The git commit of a source checkout of bqlmj (with "+dirty" if it has edits), else None."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode != 0 or not (root / ".git").exists():
            return None
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty else "")


def versions() -> dict[str, Any]:
    from importlib.metadata import version

    names = ("bqlmj", "numpy", "numba", "gymnasium", "mujoco", "rerun-sdk")
    out: dict[str, str | None] = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = version(n)
        except Exception:  # noqa: BLE001 -- a source checkout has no bqlmj metadata
            out[n] = None
    return out


def variant_document(cfg: Config) -> dict[str, Any] | None:
    """The physics variant of the runs (bqlmj.variants): its name, what it changes, its model."""
    if not cfg.variant:
        return None
    v = cfg.physics_variant
    return {
        "name": v.name,
        "title": v.title,
        "model": cfg.model_file or v.file(cfg.task) or cfg.spec.physics.mujoco.model,  # type: ignore[union-attr]
        "substeps": v.substeps,
        "force_sd": v.force_sd,
        "obs_sd": list(v.obs_sd),
        "randomize": {e.__name__: w for e, w in v.randomize},
        "draws": "per run k: bqlmj.variants.draw(variant, seed, k)" if v.randomize else None,
    }


def model_hashes(configs: tuple[Config, ...] | list[Config]) -> dict[str, Any]:
    """sha256 of every MJCF file the runs read (includes too) and of the compiled model."""
    mujoco = [c for c in configs if c.engine.mujoco]
    if not mujoco:  # no MuJoCo to import
        return {}
    from bqlmj.mujoco_backend import model_digest

    return {
        c.model_file or c.variant or c.task: model_digest(c.spec, c.model_file or None, c.physics_variant)
        for c in mujoco
    }


def chunk_size(configs: tuple[Config, ...] | list[Config], runs: int, workers: int) -> int:
    """Runs per message to a worker: the cliff walk's and mountain car's runs take
    milliseconds, so they travel in chunks (a few per worker and method); cart-pole runs
    (seconds) go one by one."""
    if configs[0].spec.physics.dt != 1.0:  # a simulated-time task: the cart-pole's long trials
        return 1
    return max(1, min(32, len(configs) * runs // (8 * workers)))


class _Terminated(Exception):
    pass


class _Signals:
    """SIGINT and SIGTERM, taken at the loop's checks only: never inside the executor's
    calls or a write, so no finished run is lost between being received and written."""

    def __enter__(self):
        self.signum = None
        self.previous = [signal.signal(n, self._take) for n in (signal.SIGINT, signal.SIGTERM)]
        return self

    def _take(self, signum, frame):
        self.signum = self.signum or signum

    def check(self):
        if self.signum == signal.SIGINT:
            raise KeyboardInterrupt
        if self.signum == signal.SIGTERM:
            raise _Terminated

    def __exit__(self, *exc):
        for n, h in zip((signal.SIGINT, signal.SIGTERM), self.previous):
            signal.signal(n, h)
        return False


def _sweep(
    opts: Options, out: Path, doc: dict[str, Any], done: list[dict[str, Any]], folder: ResultsFolder, ex: Executor
) -> Outcome:
    """Run every (method, run) not in ``done``.

    Each finished run is appended to runs.csv (rewritten sorted once at the end),
    summary.json is written at the start (``"partial": true``) and at the end. Ctrl-C
    (exit 130) or SIGTERM (143) stop the workers at once and leave the finished runs and
    a partial summary for --resume; a fault in a run (a NaN, a MuJoCo warning) or a full
    disk is reported in one line (exit 1).
    """
    from tqdm import tqdm

    metrics = opts.spec.protocol.metrics
    folder.columns, folder.order = result_columns(opts.spec), {c.method: i for i, c in enumerate(opts.configs)}
    folder.labels = labels(doc)
    runs = doc["runs"]
    finished = {(r["method"], r["run"]) for r in done}
    # Run k of every method before run k + 1 of any: the live means of a method and its backward one
    # grow side by side (results do not depend on the order: a run is its seed and index alone).
    jobs = ((cfg, k, opts.seed, True) for k in range(runs) for cfg in opts.configs if (cfg.method, k) not in finished)
    t0 = time.perf_counter()
    status, message = 0, None
    bar = tqdm(total=len(opts.configs) * runs, initial=len(done), desc=f"{opts.task} runs", unit="run", file=sys.stderr)
    live = None
    with _Signals() as signals:
        try:
            write_summary(out, doc, done, metrics, partial=True, wall=0.0)
            live = Live(opts, out, doc) if opts.record else None  # streams from the first finished run
            folder.start(done)
            last, done_text, unit = 0.0, "", opts.spec.presentation.episode_name
            for row in ex.imap(jobs, idle=True):
                if row is not None:
                    if live is not None:
                        live.curve(row)
                    folder.append(row)
                    bar.update()
                    done_text = f"done: {row['method']} run {row['run']}"
                if time.monotonic() - last > 0.5:  # and what the running runs have done so far
                    running = ex.running_episodes()
                    bar.set_postfix_str(
                        " | ".join(filter(None, (done_text, f"running: {running:,} {unit} so far" if running else "")))
                    )
                    last = time.monotonic()
                signals.check()
            if live is not None:
                run_in_thread(live.record_runs, signals.check, folder.sorted())
        except KeyboardInterrupt:
            status, message = EXIT_SIGINT, "interrupted (Ctrl-C)"
        except _Terminated:
            status, message = EXIT_SIGTERM, "terminated (SIGTERM)"
        except OSError as e:
            status, message = EXIT_FAULT, f"error: cannot write the results in {out}: {e.strerror or e}"
        except RUN_FAULTS as e:
            status, message = EXIT_FAULT, f"error: {e}"
        finally:
            bar.close()
            try:
                if live is not None:
                    live.close(lambda: signals.signum is not None or status != 0)
            except OSError as e:
                status, message = status or EXIT_FAULT, message or f"error: cannot write the results in {out}: {e}"
            if status == 0 and signals.signum is not None:  # a stop during the recording's end: said, not lost
                status, message = (
                    (EXIT_SIGINT, "interrupted (Ctrl-C)")
                    if signals.signum == signal.SIGINT
                    else (EXIT_SIGTERM, "terminated (SIGTERM)")
                )
        ex.__exit__(None, None, None)  # stop the workers before the last writes
        try:  # signals stay deferred until the folder is whole
            folder.finish()
            write_summary(out, doc, folder.sorted(), metrics, partial=status != 0, wall=time.perf_counter() - t0)
        except OSError as e:
            status = status or EXIT_FAULT
            message = (
                f"error: cannot write the results in {out}: {e.strerror or e}; runs.csv holds every "
                "finished run, summary.json may be behind"
            )
    return Outcome(status, message, out, folder.sorted(), len(opts.configs) * runs, metrics)


def listening(url: str, timeout: float = 1.0) -> bool:
    """Whether something accepts TCP connections at a gRPC URL's host and port."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=timeout):
            return True
    except OSError:
        return False


def mean_due(n: int, runs: int) -> bool:
    """Whether a method's mean curve is logged again after its n-th finished run (of ``runs``):
    at 1, 2, 4, 8, ... runs, every tenth of them and the last; at most about 17 versions, so the
    viewer takes in little more than the runs' own curves."""
    return n & (n - 1) == 0 or n % max(1, -(-runs // 10)) == 0 or n == runs


class Live:
    """The run's recording (episodes.rrd, and a --connect or --serve viewer), open from the start
    of the sweep: every finished run's learning curve as it arrives (``curve``), then the first
    --record-runs runs of each method re-run with a recorder (``record_runs``), then ``close``:
    the blueprint, the viewer's bounded wait, and the file renamed into place whole (or deleted:
    no temporary file survives, however the sweep ends)."""

    opts: Options
    path: Path  # the recording, once whole
    tmp: Path  # the recording while it is written
    rec: Recording
    configs: dict[str, Config]  # method -> its configuration

    def __init__(self, opts: Options, out: Path, doc: dict[str, Any]) -> None:
        from bqlmj.record import live_blueprint, open_recording, properties

        self.opts, self.path = opts, out / "episodes.rrd"
        self.tmp = out / f".episodes.rrd.tmp{os.getpid()}"
        connect = opts.connect if opts.connect is None or listening(opts.connect) else None
        if opts.connect and connect is None:  # Rerun would block 5 s connecting, at the start and at the end
            from tqdm import tqdm

            tqdm.write(  # on a line of its own: the progress bar is cleared and drawn again under it
                f"bqlmj.train: no viewer listens at {opts.connect}; the recording goes to the file only",
                file=sys.stderr,
            )
        self.rec = open_recording(self.tmp, connect, _SERVED[0] if _SERVED else None)
        properties(self.rec, doc)  # summary.json's document: what made the recording
        self.configs = {c.method: c for c in opts.configs}
        if self.rec.viewer is not None:  # what a viewer shows while the runs learn (the file gets the last)
            self.rec.viewer.send_blueprint(live_blueprint(opts.configs))
        self.paths: list[str] = []
        self.prefixes: list[str] = []
        self.curves: dict[str, list[Any]] = {}  # method -> the curves of its runs finished in this session
        self.versions: dict[str, int] = {}  # method -> how many means it has logged

    def curve(self, row: dict[str, Any]) -> None:
        """A finished run's curve, and at a checkpoint (``mean_due``) its method's mean and band."""
        from bqlmj.record import log_curve, log_mean
        from bqlmj.results import curve_band

        if row.get("curve") is None:
            return
        log_curve(self.rec, row["method"], row["run"], row["curve"])
        curves = self.curves.setdefault(row["method"], [])
        curves.append(row["curve"])
        if mean_due(len(curves), self.opts.runs):
            version = self.versions.get(row["method"], 0)
            log_mean(self.rec, self.configs[row["method"]], version, len(curves), curve_band(curves))
            self.versions[row["method"]] = version + 1

    def record_runs(self, rows: list[dict[str, Any]]) -> None:
        """Re-run the first --record-runs runs of each method with a recorder. Runs are
        deterministic, so the recorded run is the run of runs.csv (its metrics are checked
        against the row); knowing the row first lets the recorder pick the last learning
        episode (the cart-pole's successful trial) in advance."""
        _record_runs(self.opts, rows, self.rec, self.paths, self.prefixes)

    def close(self, stopped: Callable[[], bool] = lambda: False) -> None:
        """End the recording: the blueprint; the viewer's stream flushed for up to FLUSH_TIMEOUT s
        (less if ``stopped()``: a Ctrl-C or SIGTERM came) and let go; the file's footer written."""
        from bqlmj.record import blueprint, readable

        rec = self.rec
        try:
            rec.send_blueprint(blueprint(self.opts.spec, self.paths, self.prefixes, self.opts.configs))
            if rec.viewer is not None and not flush(rec.viewer, FLUSH_TIMEOUT, stopped):
                print(
                    f"bqlmj.train: the viewer did not take the recording within {FLUSH_TIMEOUT:.0f} s "
                    "(or the run was stopped); the file is kept",
                    file=sys.stderr,
                )
            rec.close_viewer()
            rec.flush()
            rec.disconnect()  # writes the footer: the file is valid even after Ctrl-C
        except Exception:  # noqa: BLE001 -- a sink that failed: the check below decides
            pass
        if readable(self.tmp):  # whole, footer included (a full disk cuts it)
            os.replace(self.tmp, self.path)
            print(f"recording: {self.path}  (open with: rerun {self.path})")
        else:
            self.tmp.unlink(missing_ok=True)
            raise OSError(errno.ENOSPC, "the recording could not be written whole (is the disk full?)")


FLUSH_SLICE = 0.25  # s: a flush waits in slices, so that a stop (Ctrl-C, SIGTERM) ends it within one


def flush(stream: Any, timeout: float, stopped: Callable[[], bool] = lambda: False) -> bool:
    """Wait up to ``timeout`` s for a stream's sinks (a viewer that may never answer), in slices,
    and stop waiting at once when ``stopped()`` (a Ctrl-C or SIGTERM). Whether all was taken."""
    end = time.monotonic() + timeout
    while True:
        try:
            stream.flush(timeout_sec=min(FLUSH_SLICE, max(0.0, end - time.monotonic())))
            return True
        except Exception:  # noqa: BLE001 -- Rerun raises on the timeout
            if stopped() or time.monotonic() >= end:
                return False


def _record_runs(
    opts: Options, rows: list[dict[str, Any]], rec: Recording, paths: list[str], prefixes: list[str]
) -> None:
    """Record the runs, adding the episodes' entity paths and the runs' prefixes to the lists."""
    from tqdm import tqdm

    from bqlmj.learner import make_task
    from bqlmj.learner import run as run_protocol
    from bqlmj.record import Recorder

    spec = opts.spec
    every = opts.record_every or spec.defaults.train.record_every
    chosen = {c.method: [r for r in rows if r["method"] == c.method][: max(0, opts.record_runs)] for c in opts.configs}
    bar = tqdm(total=sum(map(len, chosen.values())), desc="recording", unit="run", file=sys.stderr)
    for cfg in opts.configs:
        task = make_task(cfg)
        for row in chosen[cfg.method]:
            last = spec.protocol.learn_episodes(cfg, row) - 1
            prefix = f"{cfg.method}/run_{row['run']}"
            rc = Recorder(rec, spec, prefix, every=every, last=last)
            again = run_protocol(cfg, row["run"], row["seed"], task, recorder=rc)
            if not same_metrics(again, row):
                raise RuntimeError(f"recorded run {prefix} differs from its unrecorded run: not deterministic")
            paths += rc.logged
            prefixes.append(prefix)
            bar.set_postfix_str(f"done: {prefix}", refresh=False)
            bar.update()
    bar.close()
