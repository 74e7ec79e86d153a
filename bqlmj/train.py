"""``python -m bqlmj.train {cartpole,mountaincar,cliffwalk}``: learn under the paper's protocol.

Runs the chosen methods for ``--runs`` independent runs each (run k of a method uses
``SeedSequence(seed, spawn_key=(k,))``), in ``--workers`` processes, shows progress,
prints the paper's metrics (mean and std over runs) and writes ``runs.csv`` and
``summary.json`` in the output folder. Every hyperparameter of ``bqlmj.config.Config``
is an option (``--alpha``, ``--t-decay``, ...), applied to every chosen method.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import json
import math
import os
import platform
import signal
import sys
import time
from pathlib import Path

import numpy as np

from bqlmj.config import DEFAULT_PRESET, PRESETS, TASKS, Config, default_config
from bqlmj.executor import EXECUTORS, Executor, cpus, run_in_thread
from bqlmj.methods import names as method_names
from bqlmj.physics import PHYSICS
from bqlmj.results import (BadResults, FolderBusy, ResultsFolder, atomic_write, check_writable, csv_text,  # noqa: F401
                           parse_rows, read_rows, read_summary)

DEFAULTS = {  # what a bare `python -m bqlmj.train TASK` runs: about a minute here
    "cliffwalk": dict(methods=list(method_names()), runs=100),
    "mountaincar": dict(methods=list(method_names()), runs=100),
    "cartpole": dict(methods=["sarsa", "bq-sarsa"], runs=8),
}
FIXED = {"task", "method", "physics", "preset"}
EXIT_FAULT, EXIT_SIGINT, EXIT_SIGTERM = 1, 130, 143


class UsageError(Exception):
    """Bad input from the command line: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _parse_bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _typed(kind):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind.__name__}, got {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        return value
    parse.__name__ = kind.__name__
    return parse


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must name a folder, got {text!r}")
    return Path(text)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="python -m bqlmj.train", description=__doc__.split("\n\n")[0],
                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("task", choices=TASKS)
    ap.add_argument("--method", nargs="+", metavar="M",
                    help=f"methods to run, or all: {', '.join(method_names())} "
                         "(default: cartpole sarsa bq-sarsa; the others all)")
    ap.add_argument("--runs", type=_typed(int), help="runs per method (default: cartpole 10, others 100)")
    ap.add_argument("--seed", type=_typed(int), default=0, help="base seed of every run")
    ap.add_argument("--out", type=_folder, help="output folder (default: runs/{task}__{method}__{seed}__{time})")
    ap.add_argument("--workers", type=_typed(int), default=os.cpu_count() or 1, help="parallel processes")
    ap.add_argument("--physics", choices=PHYSICS,
                    help="who computes the dynamics: equations (the paper's closed forms), mujoco "
                         "(MuJoCo's accelerations, the paper's integration) or mujoco-native (mj_step) "
                         "(default: mujoco; the cliff walk has none and uses equations)")
    ap.add_argument("--preset", default=DEFAULT_PRESET, metavar="NAME",
                    help=f"the open choices' values: {', '.join(PRESETS)} (bqlmj/presets/; see README), "
                         "or a preset .json file; every field below still overrides it")
    ap.add_argument("--force", action="store_true", help="overwrite results already in --out")
    ap.add_argument("--executor", choices=EXECUTORS, default="local",
                    help="where runs execute: local processes, or Ray (pip install 'bqlmj[ray]')")
    ap.add_argument("--ray-address", metavar="ADDR",
                    help="join this Ray cluster (e.g. ray://head:10001 or auto); default: start a local Ray")
    ap.add_argument("--resume", type=_folder, metavar="DIR",
                    help="continue an interrupted run in DIR: same command, finished runs are kept")
    ap.add_argument("--no-record", action="store_true", help="do not write the Rerun recording episodes.rrd")
    ap.add_argument("--record-runs", type=_typed(int), default=1, help="record runs 0..K-1 of each method")
    ap.add_argument("--record-every", type=_typed(int), default=None,
                    help="record every N-th learning episode, besides the first and the last "
                         "(default: cart-pole 100, others 50)")
    hyper = ap.add_argument_group("hyperparameters (defaults: the paper's per task and method; see README)")
    for f in dataclasses.fields(Config):
        if f.name in FIXED:
            continue
        if f.type in ("str", str):
            kind = str
        else:
            kind = _parse_bool if f.type in ("bool", bool) else _typed(int if f.type in ("int", int) else float)
        hyper.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=kind, default=None,
                           metavar=f.name.upper())
    return ap


def resolve(args) -> list[Config]:
    """The configurations of the chosen methods, with overrides; ValueError if invalid."""
    methods = args.method or DEFAULTS[args.task]["methods"]
    if "all" in methods:
        methods = list(method_names())
    unknown = [m for m in methods if m not in method_names()]
    if unknown:
        raise ValueError(f"unknown method {unknown[0]!r}; choose from {', '.join(method_names())} or all")
    if len(set(methods)) != len(methods):
        raise ValueError("a method is named twice in --method")
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(Config)
                 if f.name not in FIXED and getattr(args, f.name) is not None}
    physics = args.physics or ("equations" if args.task == "cliffwalk" else "mujoco")
    return [default_config(args.task, m, preset=args.preset, physics=physics, **overrides) for m in methods]


def summarize(rows: list[dict], metrics: tuple[str, ...]) -> dict:
    out = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        sel = [r for r in rows if r["method"] == method]
        out[method] = {"runs": len(sel)}
        for m in metrics:
            v = np.array([r[m] for r in sel], dtype=float)
            v = v[np.isfinite(v)]
            out[method][m] = {"mean": float(v.mean()) if v.size else None,
                              "std": float(v.std(ddof=1)) if v.size > 1 else None}
    return out


def versions() -> dict:
    from importlib.metadata import version

    names = ("bqlmj", "numpy", "numba", "gymnasium", "mujoco", "rerun-sdk")
    out = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = version(n)
        except Exception:  # noqa: BLE001 -- a source checkout has no bqlmj metadata
            out[n] = None
    return out


def model_hashes(configs: list[Config]) -> dict:
    """sha256 of every MJCF file the runs read (includes too) and of the compiled model."""
    from bqlmj.mujoco_backend import model_digest

    return {c.model_file or c.task: model_digest(c.task, c.model_file or None)
            for c in configs if c.physics != "equations"}


COMPARED = ("task", "runs", "seed", "physics", "preset", "config", "models")


def check_resume(out: Path, doc: dict) -> list[dict]:
    """The finished rows of an interrupted run in ``out``, each validated; ValueError unless
    its configuration is ``doc``'s and every row is one of its runs."""
    old = read_summary(out)
    for key in COMPARED:
        if old.get(key) != doc[key]:
            raise ValueError(f"--resume {out}: the configuration differs from the one there ({key})")
    doc["resume_commands"] = old.get("resume_commands", []) + [doc["command"]]
    doc["command"] = old["command"]  # the command whose results these are
    methods = {m: i for i, m in enumerate(doc["config"])}
    return read_rows(out / "runs.csv", result_columns(doc["task"]), methods, doc["runs"], doc["seed"])


def result_columns(task: str) -> list[str]:
    from bqlmj.protocols import METRICS

    return ["method", "run", "seed", *METRICS[task]]


def format_table(summary: dict, metrics: tuple[str, ...]) -> str:
    head = f"{'method':<15}" + "".join(f"{m:>22}" for m in metrics)
    lines = [head, "-" * len(head)]
    for method, s in summary.items():
        cells = []
        for m in metrics:
            mean, std = s[m]["mean"], s[m]["std"]
            cells.append(f"{'n/a' if mean is None else f'{mean:.4g}'} ± {'n/a' if std is None else f'{std:.3g}'}")
        lines.append(f"{method:<15}" + "".join(f"{c:>22}" for c in cells))
    return "\n".join(lines)


def open_out(out: Path, force: bool, resume: bool) -> ResultsFolder:
    """Create (or, with ``resume``, find) the folder and lock it for this process."""
    try:
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {out} is a file, not a folder")
        if resume and not out.is_dir():
            raise ValueError(f"--resume {out}: no summary.json there to resume from")
        out.mkdir(parents=True, exist_ok=True)
        folder = ResultsFolder(out, [], {}).lock()
        check_writable(out)  # a folder on a full disk fails here, not mid-run
    except OSError as e:
        raise ValueError(f"--out {str(out)[:80]} cannot be written: {e.strerror or e}") from None
    if not resume and (out / "runs.csv").exists() and not force:
        folder.close()
        raise ValueError(f"--out {out} already holds results (runs.csv); pass --force to overwrite")
    return folder


MAX_RUNS = 1_000_000  # runs x methods in one call: rows are kept in memory for the final sort


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser().parse_args(argv)
        configs = resolve(args)
        runs = args.runs if args.runs is not None else DEFAULTS[args.task]["runs"]
        check_options(args, configs, runs)
        if configs[0].physics != "equations":
            from bqlmj.mujoco_backend import load_model

            load_model(args.task, configs[0].model_file or None)
        doc = base_document(args, configs, runs, argv)
        if args.resume:
            out = args.resume
        else:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            label = configs[0].method if len(configs) == 1 else f"{len(configs)}methods"
            out = args.out or Path("runs") / f"{args.task}__{label}__{args.seed}__{stamp}"
        workers = args.workers if args.executor == "ray" else min(args.workers, cpus(), len(configs) * runs)
        if workers < args.workers and args.workers > cpus():
            print(f"bqlmj.train: --workers {args.workers} capped at {workers}: the CPUs this process may use",
                  file=sys.stderr)
        ex = Executor(workers, args.executor, args.ray_address, chunksize=chunk_size(args.task, configs, runs, workers))
        ex.__enter__()  # Ray's address is checked here, before any file is written
    except (UsageError, ValueError) as e:
        print(f"bqlmj.train: error: {e}", file=sys.stderr)
        return 2
    try:
        try:
            folder = open_out(out, args.force, bool(args.resume))
            try:
                done = check_resume(out, doc) if args.resume else []
            except ValueError:
                folder.close()
                raise
        except ValueError as e:
            print(f"bqlmj.train: error: {e}", file=sys.stderr)
            return 2
        try:
            return train(args, configs, out, doc, done, folder, ex)
        finally:
            folder.close()
    finally:
        ex.__exit__(None, None, None)


def check_options(args, configs: list[Config], runs: int) -> None:
    """Every option that the configuration does not check; ValueError naming it."""
    if not 1 <= runs <= MAX_RUNS // len(configs):
        raise ValueError(f"--runs must be in 1..{MAX_RUNS // len(configs)} for {len(configs)} method(s) "
                         f"(at most {MAX_RUNS:,} runs in one call), got {runs}")
    if not 0 <= args.seed < 2**63:
        raise ValueError(f"--seed must be in 0..2**63-1, got {args.seed}")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.record_every is not None and args.record_every < 1:
        raise ValueError(f"--record-every must be >= 1, got {args.record_every}")
    if args.record_runs < 0:
        raise ValueError(f"--record-runs must be >= 0, got {args.record_runs}")
    if args.executor == "ray":
        from bqlmj.ray_executor import require

        require()
    elif args.ray_address:
        raise ValueError("--ray-address goes with --executor ray")
    if args.resume and (args.force or args.out):
        raise ValueError("--resume DIR names the folder: it goes with neither --out nor --force")


def chunk_size(task: str, configs: list[Config], runs: int, workers: int) -> int:
    """Runs per message to a worker: the cliff walk's and mountain car's runs take
    milliseconds, so they travel in chunks (a few per worker and method); cart-pole runs one by one."""
    if task == "cartpole":
        return 1
    return max(1, min(32, len(configs) * runs // (8 * workers)))


def base_document(args, configs: list[Config], runs: int, argv: list[str]) -> dict:
    return {
        "task": args.task, "runs": runs, "seed": args.seed, "physics": configs[0].physics,
        "preset": args.preset,
        "command": ["python", "-m", "bqlmj.train", *argv],
        "seeds": "run k of every method: numpy SeedSequence(seed, spawn_key=(k,))",
        "config": {c.method: c.to_dict() for c in configs},
        "models": model_hashes(configs),
        "versions": versions(),
    }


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


def train(args, configs: list[Config], out: Path, doc: dict, done: list[dict], folder: ResultsFolder,
          ex: Executor) -> int:
    """Run every (method, run) not in ``done``; returns the exit status.

    Each finished run is appended to runs.csv (rewritten sorted once at the end),
    summary.json is written at the start (``"partial": true``) and at the end. Ctrl-C
    (exit 130) or SIGTERM (143) stop the workers at once and leave the finished runs and
    a partial summary for --resume; a fault in a run (a NaN, a MuJoCo warning) or a full
    disk is reported in one line (exit 1).
    """
    from tqdm import tqdm

    from bqlmj.protocols import METRICS

    metrics = METRICS[args.task]
    folder.columns, folder.order = result_columns(args.task), {c.method: i for i, c in enumerate(configs)}
    runs = doc["runs"]
    finished = {(r["method"], r["run"]) for r in done}
    jobs = ((cfg, k, args.seed) for cfg in configs for k in range(runs) if (cfg.method, k) not in finished)
    t0 = time.perf_counter()
    status, message = 0, None
    bar = tqdm(total=len(configs) * runs, initial=len(done), desc=f"{args.task} runs", unit="run", file=sys.stderr)
    with _Signals() as signals:
        try:
            write_summary(out, doc, done, metrics, partial=True, wall=0.0)
            folder.start(done)
            last = 0.0
            for row in ex.imap(jobs, idle=True):
                if row is not None:
                    folder.append(row)
                    bar.update()
                    if time.monotonic() - last > 0.1:
                        bar.set_postfix_str(f"done: {row['method']} run {row['run']}", refresh=False)
                        last = time.monotonic()
                signals.check()
            if not args.no_record:
                run_in_thread(record, signals.check, args, configs, folder.sorted(), out)
        except KeyboardInterrupt:
            status, message = EXIT_SIGINT, "interrupted (Ctrl-C)"
        except _Terminated:
            status, message = EXIT_SIGTERM, "terminated (SIGTERM)"
        except OSError as e:
            status, message = EXIT_FAULT, f"error: cannot write the results in {out}: {e.strerror or e}"
        except (ArithmeticError, RuntimeError) as e:
            status, message = EXIT_FAULT, f"error: {e}"
        finally:
            bar.close()
        ex.__exit__(None, None, None)  # stop the workers before the last writes
        try:  # signals stay deferred until the folder is whole
            folder.finish()
            write_summary(out, doc, folder.sorted(), metrics, partial=status != 0, wall=time.perf_counter() - t0)
        except OSError as e:
            status = status or EXIT_FAULT
            message = (f"error: cannot write the results in {out}: {e.strerror or e}; runs.csv holds every "
                       "finished run, summary.json may be behind")
    rows = folder.sorted()
    if status:
        print(f"bqlmj.train: {message}; {len(rows)} of {len(configs) * runs} runs finished in {out}; "
              f"continue with the same options and --resume {out} in place of --out", file=sys.stderr)
        return status
    print(format_table(summarize(rows, metrics), metrics))
    print(f"results: {out / 'runs.csv'}, {out / 'summary.json'}")
    return 0


def write_summary(out: Path, doc: dict, rows: list[dict], metrics, partial: bool, wall: float) -> None:
    full = {**doc, "partial": partial, "finished_runs": len(rows), "methods": summarize(rows, metrics),
            "wall_time_s": wall}
    atomic_write(out / "summary.json", json.dumps(full, indent=2) + "\n")


def same_metrics(a: dict, b: dict) -> bool:
    """Equal metrics apart from time_s, NaN equal to NaN (a TLE with no successful test)."""
    keys = [k for k in a if k != "time_s"]
    return all(a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in keys)


def record(args, configs: list[Config], rows: list[dict], out: Path) -> None:
    """Re-run the first --record-runs runs of each method with a recorder into episodes.rrd.

    Runs are deterministic, so the recorded run is the run of runs.csv; its metrics are
    checked against the row. Knowing the row first lets the recorder pick the last
    learning episode (the cart-pole's successful trial) in advance.
    """
    from bqlmj.record import open_recording, readable

    path = out / "episodes.rrd"
    tmp = out / f".episodes.rrd.tmp{os.getpid()}"
    rec = open_recording(tmp)
    try:
        _record_runs(args, configs, rows, rec)
    finally:
        try:
            rec.flush()
            rec.disconnect()  # writes the footer: the file is valid even after Ctrl-C
        except Exception:  # noqa: BLE001 -- a sink that failed: the check below decides
            pass
        if readable(tmp):  # whole, footer included (a full disk cuts it)
            os.replace(tmp, path)
        else:
            tmp.unlink(missing_ok=True)
            raise OSError(errno.ENOSPC, "the recording could not be written whole (is the disk full?)")
    print(f"recording: {path}  (open with: rerun {path})")


def _record_runs(args, configs: list[Config], rows: list[dict], rec) -> None:
    from bqlmj.protocols import make_task, run as run_protocol, task_key
    from bqlmj.record import Recorder, blueprint

    every = args.record_every or (100 if args.task == "cartpole" else 50)
    paths, prefixes = [], []
    for cfg in configs:
        task = make_task(*task_key(cfg))
        for row in [r for r in rows if r["method"] == cfg.method][: max(0, args.record_runs)]:
            last = row["trials"] - 1 if cfg.task == "cartpole" else cfg.episodes - 1
            prefix = f"{cfg.method}/run_{row['run']}"
            rc = Recorder(rec, cfg.task, prefix, every=every, last=last)
            again = run_protocol(cfg, row["run"], row["seed"], task, recorder=rc)
            if not same_metrics(again, row):
                raise RuntimeError(f"recorded run {prefix} differs from its unrecorded run: not deterministic")
            paths += rc.logged
            prefixes.append(prefix)
        if paths:  # after each method: an interrupted recording has its layout too
            rec.send_blueprint(blueprint(args.task, paths, prefixes))


if __name__ == "__main__":
    sys.exit(main())
