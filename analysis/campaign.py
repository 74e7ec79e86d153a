"""A session's command line and its record: the options every analysis session takes, the checks
of its folder before its first run (one line on stderr and exit 2 for each bad input), its store
opened from its journal on --resume, and ``Campaign``, every part of a long session on record in
``session.json``, with the one line that ends a stopped part."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from analysis.common import atomic, dump_json
from analysis.store import Context, compact_path, Store
from bqlmj.config import DEFAULT_PRESET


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


def guarded_main(prog: str, body, argv, journal: bool = True) -> int:
    """An analysis tool's command line: ``body(argv)``'s exit status (argv: sys.argv's by default),
    or 1 with one line when a file cannot be written (a campaign's adds that its journal keeps
    every finished run; ``journal=False`` for a tool that keeps none)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        return body(argv)
    except OSError as e:  # a full disk, a folder made read-only under the run: one line, as train says it
        where = f"{e.filename}: " if e.filename else ""
        kept = " (the journal keeps every finished run)" if journal else ""
        print(f"{prog}: error: {where}{e.strerror or e}{kept}", file=sys.stderr)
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
