"""Shared machinery of the analysis scripts: the cells they need, run once, in parallel.

A *cell* is (task, method, overrides): one configuration of the paper's experiments.
Scripts name the cells they need (``cells(ctx)``); ``Store.ensure`` runs every missing
(cell, run) on the session's executor (local processes or Ray), keeps the rows with their
learning curves, and ``Store.rows(cell)`` hands them out. Runs use the seed and run
index alone, so a cell asked for by several scripts is run once, and the same seeds
pair runs across methods (the mountain car's starts are shared by all of them).
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bqlmj.config import DEFAULT_PRESET, default_config
from bqlmj.executor import Executor
from bqlmj import tasks
from bqlmj.results import atomic_write

PAPER_RUNS = {"cliffwalk": 100, "mountaincar": 100, "cartpole": 50}
QUICK_RUNS = {"cliffwalk": 4, "mountaincar": 3, "cartpole": 3}
QUICK_BUDGET = {
    "cliffwalk": {},
    "mountaincar": {"episodes": 40, "test_episodes": 10},
    "cartpole": {"episodes": 60, "max_steps": 3000},
}


@dataclass
class Context:
    physics: str = "equations"
    quick: bool = False
    workers: int = os.cpu_count() or 1
    out: Path = Path("reproduction")
    seed: int = 0
    executor: str = "local"
    ray_address: str | None = None
    runs_fraction: float = 1.0  # of the paper's run counts
    task_runs: tuple = ()  # (task, runs) pairs that override runs_fraction for those tasks
    preset: str = DEFAULT_PRESET  # the open choices' values (bqlmj/presets/), unless a cell overrides it
    variant: str = ""  # a physics variant (bqlmj.variants) for every task that has one of that name

    def runs(self, task: str) -> int:
        if self.quick:
            return QUICK_RUNS[task]
        return dict(self.task_runs).get(task) or max(3, int(round(PAPER_RUNS[task] * self.runs_fraction)))

    def cell(self, task: str, method: str, runs: int | None = None, **overrides) -> tuple:
        budget = QUICK_BUDGET[task] if self.quick else {}
        physics = self.physics if has_physics(task) else "equations"
        variant = {"variant": self.variant} if self.variant in tasks.get(task).physics.variants else {}
        return (
            task,
            method,
            physics,
            tuple(sorted({**budget, "preset": self.preset, **variant, **overrides}.items())),
            runs if runs is not None else self.runs(task),
        )


def has_physics(task: str) -> bool:
    """Whether the physics of ``task`` can change: it has a MuJoCo model (the cliff walk has none,
    and runs under the equations only)."""
    return tasks.get(task).physics.mujoco is not None


COMPACT_S = 300.0  # s between rewrites of the compact journal while runs are made


def compact_path(journal: Path) -> Path:
    """The compact journal beside a working one: runs.jsonl -> runs.jsonl.gz."""
    return journal.with_name(journal.name + ".gz")


@dataclass
class Store:
    ctx: Context
    results: dict = field(default_factory=dict)  # (cell without its run count, run) -> row: see ``key``
    wall: float = 0.0  # seconds spent running
    executor: Executor | None = None  # the session's, set by its owner: workers compile once
    journal: Path | None = None  # every finished run is appended here (one JSON line)
    resumed: int = 0  # runs taken from the journal of an earlier session
    curves: bool = True  # rows keep their learning curves (the confirmatory run reads none)
    compact: bool = False  # also keep the compact journal, journal + ".gz" (``write_compact``)
    borrowed: set = field(default_factory=set)  # keys of runs read from another session's journal (``borrow``)

    def load(self) -> int:
        """Take the finished runs of an earlier session from its journals, the compact one (a
        fresh clone has only it) and then the working one; returns how many."""
        if self.journal is None:
            return 0
        texts = []
        if compact_path(self.journal).exists():
            try:
                texts.append(gzip.decompress(compact_path(self.journal).read_bytes()).decode())
            except (OSError, EOFError, UnicodeDecodeError):
                raise ValueError(f"{compact_path(self.journal)} is not a whole gzip journal: it is damaged") from None
        if self.journal.exists():
            texts.append(self.journal.read_text())
        lines = [line for text in texts for line in text.splitlines() if line.strip()]
        for i, line in enumerate(lines):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                if i == len(lines) - 1:  # the last line, cut by an interruption
                    continue
                raise ValueError(f"{self.journal}: line {i + 1} is not JSON: the journal is damaged") from None
            try:
                row = dict(entry["row"])
                self.results[key(_cell(entry["cell"]), entry["run"])] = row
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{self.journal}: line {i + 1} is not a run's entry (cell, run, row)") from None
            if "seed" in row and row["seed"] != self.ctx.seed:
                raise ValueError(
                    f"{self.journal}: line {i + 1} is a run of seed {row['seed']}, not this session's "
                    f"{self.ctx.seed}: another plan's runs"
                )
        return len(self.results)

    @classmethod
    def read_only(cls, ctx: Context, folder: Path) -> "Store":
        """The finished runs of ``folder``'s journals (the compact one and any working one), in a
        store that writes no journal: another session's results, read and never touched."""
        store = cls(ctx, journal=folder / "runs.jsonl")
        store.load()
        store.journal = None
        return store

    def borrow(self, other: "Store") -> int:
        """Take the runs of another session's store that this one lacks, to read: they are never
        written into this store's journals (that session owns them). Returns how many."""
        new = [k for k in other.results if k not in self.results]
        self.results.update((k, other.results[k]) for k in new)
        self.borrowed.update(new)
        return len(new)

    def write_compact(self) -> None:
        """Every run of the store, one JSON line each in a fixed order, gzip-compressed (no time
        stamp in the header: the same runs give the same bytes), written atomically: what a
        long session commits so that a fresh clone can resume it."""
        if self.journal is None or not self.compact:
            return
        entries = (
            {"cell": c, "run": k, "row": r} for (c, k), r in self.results.items() if (c, k) not in self.borrowed
        )  # cells without their run counts
        lines = sorted(json.dumps(e, sort_keys=True) for e in entries)
        data = gzip.compress(("\n".join(lines) + "\n").encode(), mtime=0)
        path = compact_path(self.journal)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def ensure(self, cells, label="runs"):
        """Run every (cell, run) not yet in the store, in parallel; rows come back tagged."""
        from tqdm import tqdm

        jobs, keys, queued = [], [], set()
        for cell in dict.fromkeys(cells):
            task, method, physics, overrides, runs = cell
            cfg = default_config(task, method, physics=physics, **dict(overrides))
            for k in range(runs):
                if (
                    key(cell, k) not in self.results and key(cell, k) not in queued
                ):  # one cell asked at two counts: once
                    queued.add(key(cell, k))
                    jobs.append((cfg, k, self.ctx.seed, self.curves, len(keys)))
                    keys.append((cell, k))
        if not jobs:
            return
        t0 = last = time.perf_counter()
        journal = open(self.journal, "a") if self.journal else None
        try:
            with tqdm(total=len(jobs), desc=label, unit="run", file=sys.stderr) as bar:
                for row in self.executor.imap(jobs):
                    cell, k = keys[row.pop("tag")]
                    self.results[key(cell, k)] = row
                    if journal:  # one write per line: an interruption cuts at most the last line
                        journal.write(json.dumps({"cell": cell, "run": k, "row": row}) + "\n")
                        journal.flush()
                    bar.update()
                    if self.compact and time.perf_counter() - last > COMPACT_S:
                        self.write_compact()
                        last = time.perf_counter()
        finally:  # an interruption too leaves the compact journal of every finished run
            if journal:
                journal.close()
            self.write_compact()
            self.wall += time.perf_counter() - t0

    def drawn(self, cell) -> int:
        """How many consecutive runs 0, 1, ... of ``cell`` the store holds."""
        n = 0
        while key(cell, n) in self.results:
            n += 1
        return n

    def rows(self, cell) -> list[dict]:
        return [self.results[key(cell, k)] for k in range(cell[4])]

    def metric(self, cell, name) -> np.ndarray:
        return np.array([r[name] for r in self.rows(cell)], dtype=float)


def key(cell, k: int) -> tuple:
    """Where run k of a cell is kept: run k depends on the seed and k alone, not on how many
    runs the cell has, so a cell asked for with more runs reuses the ones it has."""
    return cell[:4], k


def _cell(obj) -> tuple:
    """A cell read back from JSON (with its run count, or without it: a compact journal's): lists
    become the tuples it was made of."""
    task, method, physics, overrides, *runs = obj
    return task, method, physics, tuple(tuple(kv) for kv in overrides), (runs[0] if runs else 0)


def execution_arguments(ap, seed: bool = True) -> None:
    """Where the runs execute (--workers, --executor, --ray-address) and, with ``seed``, --seed."""
    from bqlmj.executor import EXECUTORS

    ap.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel processes (default: %(default)s, this machine's CPUs)",
    )
    ap.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local processes, or a Ray cluster beyond one machine (default: %(default)s)",
    )
    ap.add_argument("--ray-address", help="the Ray cluster to join (default: a local one; with --executor ray)")
    if seed:
        ap.add_argument("--seed", type=int, default=0, help="base seed of every run (default: %(default)s)")


def plan_session_arguments(ap) -> None:
    """What a session under a frozen plan takes beside --out (robustness, survival): --resume,
    --force, --allow-unfrozen."""
    ap.add_argument("--resume", action="store_true", help="keep the runs journaled in --out by an interrupted run")
    ap.add_argument("--force", action="store_true", help="start anew in an --out that holds a run")
    ap.add_argument(
        "--allow-unfrozen", action="store_true", help="run under a plan that is not committed as it is (labelled so)"
    )


def guarded_main(prog: str, body, argv) -> int:
    """A campaign's command line: ``body(argv)``'s exit status (argv: sys.argv's by default), or 1
    with one line when a file cannot be written (the journal keeps every finished run)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        return body(argv)
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        print(f"{prog}: error: {where}{e.strerror or e} (the journal keeps every finished run)", file=sys.stderr)
        return 1


def session_arguments(ap, out: str) -> None:
    """The options every analysis session takes: run counts, workers, executor, seed, output
    folder and its journal, preset."""
    from bqlmj.config import PRESETS

    ap.add_argument("--quick", action="store_true", help="a few runs and small budgets (for tests)")
    ap.add_argument("--out", type=Path, default=Path(out), help="the report's folder (default: %(default)s)")
    execution_arguments(ap)
    ap.add_argument(
        "--runs-fraction",
        type=float,
        default=1.0,
        help="run this fraction of the paper's run counts (at least 3 per cell: the report's intervals "
        "need them; default: %(default)s)",
    )
    ap.add_argument(
        "--resume", action="store_true", help="keep the runs journaled in --out/runs.jsonl by an interrupted session"
    )
    ap.add_argument(
        "--force",
        action="store_true",
        help="start anew in an --out that holds an earlier session's journal (it is deleted)",
    )
    ap.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        choices=PRESETS,
        help="the open choices' values (bqlmj/presets/) of the tables, figures and claims (default: %(default)s)",
    )


def check_session(args, prog: str) -> bool:
    """Whether the session's options are usable (else one line on stderr); makes --out and
    turns SIGTERM into KeyboardInterrupt (the journal keeps the finished runs)."""
    if args.workers < 1 or not 0 < args.runs_fraction <= 1:
        print(f"{prog}: error: --workers must be >= 1 and --runs-fraction in (0, 1]", file=sys.stderr)
        return False
    if not 0 <= args.seed < 2**63:
        print(f"{prog}: error: --seed must be in 0..2**63-1, got {args.seed}", file=sys.stderr)
        return False
    return check_executor(args, prog) and check_out(args, prog)


def check_executor(args, prog: str) -> bool:
    """Whether --executor can run here (Ray installed for ray; --ray-address only with it), else
    one line on stderr."""
    if getattr(args, "ray_address", None) and args.executor != "ray":
        print(f"{prog}: error: --ray-address goes with --executor ray", file=sys.stderr)
        return False
    if args.executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            print(f"{prog}: error: --executor ray needs Ray: pip install 'bqlmj[ray]'", file=sys.stderr)
            return False
    return True


def check_stamp(args, made_by: str, prog: str) -> bool:
    """Whether --resume continues runs made under ``made_by`` (the plan's hash, or what else the
    runs depend on), by --out's plan.sha256 (else one line on stderr). Nothing to check without
    --resume."""
    stamp = args.out / "plan.sha256"
    if args.resume and (not stamp.exists() or stamp.read_text().strip() != made_by):
        was = stamp.read_text().strip()[:16] if stamp.exists() else "none"
        print(
            f"{prog}: error: --resume: the runs in {args.out} were made under plan {was}, not {made_by[:16]}: "
            "a changed plan starts anew in another --out",
            file=sys.stderr,
        )
        return False
    return True


def check_out(args, prog: str) -> bool:
    """Whether --out is usable (else one line on stderr): an earlier session's journal there is
    kept unless --resume or --force; makes the folder and turns SIGTERM into KeyboardInterrupt
    (the journal keeps the finished runs)."""
    import signal

    journals = [args.out / "runs.jsonl", compact_path(args.out / "runs.jsonl")]
    if any(j.exists() for j in journals) and not args.resume and not args.force:
        print(
            f"{prog}: error: {args.out} holds an earlier session's runs: --resume it or --force a new one",
            file=sys.stderr,
        )
        return False
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"{prog}: error: --out {args.out} cannot be written: {e.strerror or e}", file=sys.stderr)
        return False
    if not lock_out(args.out, prog):
        return False
    signal.signal(signal.SIGTERM, lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    return True


_LOCKED: dict = {}  # folder -> the descriptor whose lock this process holds until it exits


def lock_out(out: Path, prog: str) -> bool:
    """Take ``out`` for this process, as ``train`` takes its folder (an exclusive flock on the
    folder, released when the process ends however it ends); one line on stderr if another
    process holds it."""
    import fcntl  # POSIX: the package's platforms

    key = str(out.resolve())
    if key in _LOCKED:
        return True
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        print(
            f"{prog}: error: {out} is being written by another process; wait for it or choose another --out",
            file=sys.stderr,
        )
        return False
    _LOCKED[key] = fd
    return True


def refused_unfrozen(args, frozen: str | None, prog: str) -> bool:
    """Whether a session that decides is refused its plan ``args.plan``: not committed as it is
    (``frozen`` None) and no --allow-unfrozen; then one line on stderr."""
    if frozen or args.allow_unfrozen:
        return False
    print(
        f"{prog}: error: {args.plan} is not committed as it is: freeze it in a commit first (or --allow-unfrozen)",
        file=sys.stderr,
    )
    return True


def stamped_store(args, ctx: Context, made_by: str, prog: str) -> Store | None:
    """A campaign's folder made ready for its first run, in one order: --resume's stamp, the
    executor and --out checked; --out stamped with ``made_by`` (what its runs depend on: the
    plan's sha256, or a pilot's seed); its store opened (on --resume, the journal read and
    checked against session.json), compact and without curves, as the campaigns commit it.
    None after one line on stderr."""
    if not (check_stamp(args, made_by, prog) and check_executor(args, prog) and check_out(args, prog)):
        return None
    atomic(args.out / "plan.sha256", made_by + "\n")
    try:
        store = open_store(ctx, args)
    except ValueError as e:
        print(f"{prog}: error: --resume: {e}", file=sys.stderr)
        return None
    store.curves, store.compact = False, True
    return store


def read_session(path: Path) -> dict:
    """A campaign's ``session.json``: a dict with its ``parts`` (a list of dicts) and its ``runs``
    (a count); ValueError naming the file when it is anything else (garbage, a list, cut)."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path} is not a campaign's session.json ({e})") from None
    parts = doc.get("parts") if isinstance(doc, dict) else None
    runs = doc.get("runs") if isinstance(doc, dict) else None
    if not (isinstance(parts, list) and all(isinstance(p, dict) for p in parts)) or type(runs) is not int:
        raise ValueError(f"{path} is not a campaign's session.json (it needs its parts and its runs)")
    return doc


def open_store(ctx: Context, args) -> Store:
    """The session's store, journaled in --out/runs.jsonl (kept with --resume, else started anew).
    On --resume the journals must hold every run the folder's ``session.json`` says it kept: a
    journal cut, emptied or replaced is refused, never read as "no runs yet" and run again."""
    store = Store(ctx, journal=args.out / "runs.jsonl")
    if args.resume:
        session = args.out / "session.json"
        kept = read_session(session)["runs"] if session.exists() else 0
        store.resumed = store.load()
        if store.resumed < kept:
            raise ValueError(
                f"{compact_path(store.journal)} holds {store.resumed} runs, but {session} records {kept}: the "
                "journal is damaged or cut (restore it, e.g. git checkout; --force starts anew)"
            )
        print(f"resuming: {store.resumed} finished runs from {store.journal}(.gz)", file=sys.stderr)
    else:
        store.journal.unlink(missing_ok=True)
        compact_path(store.journal).unlink(missing_ok=True)
    return store


class Campaign:
    """A long session's ``session.json``: every part of the campaign, when, how long, how many runs
    and at what load. A part is on record from its start ("running (cut)" until it ends), so a part
    killed before its end (kill -9, a lost machine) still shows; ``end`` closes it. A report
    regenerated from a finished journal adds no part."""

    def __init__(self, path: Path, store: "Store", resume: bool, workers: int):
        self.path, self.store, self.workers = path, store, workers
        self.parts = read_session(path)["parts"] if resume and path.exists() else []
        self.t0, self.before = time.perf_counter(), self.own()
        self.here = {"start": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "ended": CUT}
        self.here |= {"commit": code_commit(), "resumed": store.resumed}
        self.parts.append(self.here)
        self.end(CUT)

    def own(self) -> int:
        return len(self.store.results) - len(self.store.borrowed)

    def end(self, ended: str) -> dict:
        """Close this part as ``ended`` ("finished", "interrupted") and write the file: the doc."""
        made = self.own() - self.before
        self.here.update(
            end=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            ended=ended,
            wall_s=round(time.perf_counter() - self.t0),
            runs_made=made,
            load=round(os.getloadavg()[0], 1),
            workers=self.workers,
        )
        if ended != CUT and not made and len(self.parts) > 1:
            self.parts.remove(self.here)
        doc = {"parts": self.parts, "runs": self.own(), "wall_s": sum(x.get("wall_s", 0) for x in self.parts)}
        dump_json(self.path, doc)
        return doc

    def stop(self, prog: str, e: BaseException) -> int:
        """Close this part after Ctrl-C or SIGTERM or a run that failed, and say so (``stopped``)."""
        self.end("interrupted" if isinstance(e, KeyboardInterrupt) else "stopped: a run failed")
        return stopped(prog, e, self.own(), f"{self.store.journal}(.gz)" if self.store.compact else self.store.journal)


def stopped(prog: str, e: BaseException, finished: int, journal: Path | str) -> int:
    """The one line that ends a session stopped by Ctrl-C or SIGTERM (exit 130) or by a run that
    failed (exit 1: an error in the run, or on Ray a run that failed twice, its node lost both
    times): what stopped it, where the finished runs are kept, and how to go on."""
    what, code = stop_reason(e)
    print(
        f"{prog}: {what}; {finished} finished runs are in {journal}; continue with the same options and --resume",
        file=sys.stderr,
    )
    return code


def stop_reason(e: BaseException) -> tuple[str, int]:
    """What stopped a session, and its exit status: "interrupted" (Ctrl-C, SIGTERM: 130), or
    "stopped: " and the failed run's first line (1)."""
    if isinstance(e, KeyboardInterrupt):
        return "interrupted", 130
    return f"stopped: {str(e).splitlines()[0] if str(e) else type(e).__name__}", 1


CUT = "running (cut)"  # a part's state until it ends: what a killed part keeps


def code_commit() -> str:
    """The commit of the code a part runs (its workers import this tree), with "+edits" when
    bqlmj/ or analysis/ differ from it; "" outside a git checkout."""
    top = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=top, capture_output=True, text=True, check=True)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "bqlmj", "analysis/*.py", "analysis/stats", "models"],
            cwd=top,
            capture_output=True,
            text=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return ""
    return head.stdout.strip()[:12] + ("+edits" if dirty.stdout.strip() else "")


def flat_row(r: dict) -> dict:
    """A row with one value per cell: an interval (a pair under a name ending in ``ci``)
    becomes ``_lo``, ``_hi``; another pair ``_a``, ``_b`` (the claim's A and B); a longer
    sequence its items joined by "; "; None and NaN an empty cell."""
    out = {}
    for k, v in r.items():
        if isinstance(v, (tuple, list)) and len(v) == 2:
            lo, hi = ("_lo", "_hi") if k.endswith("ci") else ("_a", "_b")
            out[k + lo], out[k + hi] = ("" if x is None else x for x in v)
        elif isinstance(v, (tuple, list)):
            out[k] = "; ".join(map(str, v))
        else:
            out[k] = "" if v is None or (isinstance(v, float) and math.isnan(v)) else v
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    buf = io.StringIO()
    w = csv.DictWriter(buf, list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic(path, buf.getvalue())


def atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, text)


def save_png(fig, path: Path, dpi: int = 100) -> None:
    """A matplotlib figure as a PNG at ``path``, atomically (a kill or a full disk leaves the earlier
    one), with no software stamp in it; the figure is closed."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=dpi, metadata={"Software": None})
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)


def shown(path: Path) -> str:
    """A path as a committed page names it: relative to the clone where it lies inside it (no
    machine's absolute path), else as given."""
    try:
        return Path(path).resolve().relative_to(Path(__file__).resolve().parent.parent).as_posix()
    except ValueError:
        return str(path)


def section_only(name: str, doc: str) -> int:
    """What ``python -m analysis.<name>`` does for a module that is a section of another tool's
    report: ``--help`` shows its docstring; anything else says where it runs, in one line (exit 2)."""
    import argparse

    ap = argparse.ArgumentParser(prog=f"python -m analysis.{name}", description=doc.split("\n\n")[0])
    ap.epilog = "A section of analysis.reproduce's report, not a tool of its own: python -m analysis.reproduce"
    ap.parse_args()
    print(
        f"analysis.{name}: error: a section of analysis.reproduce's report: run python -m analysis.reproduce "
        f"(--skip leaves sections out)",
        file=sys.stderr,
    )
    return 2


def fmt(x, digits=4) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}g}"


def metrics_of(task: str) -> tuple[str, ...]:
    return tuple(m for m in tasks.get(task).protocol.metrics if m != "time_s")


def dump_json(path: Path, obj) -> None:
    atomic(path, json.dumps(obj, indent=2, default=float) + "\n")


def runs_table(d: dict) -> str:
    """A design's runs per cell as a plan's [runs] table: one line per claim, its changes inline."""
    per: dict[str, dict] = {}
    for cell in d["cells"]:
        per.setdefault(cell["id"], {})[cell["variant"]] = cell["runs"]
    return "\n".join(
        f"{cid} = {{ {', '.join(f'{json.dumps(v)} = {n}' for v, n in vs.items())} }}" for cid, vs in per.items()
    )
