"""``python -m bqlmj.train {cartpole,mountaincar,cliffwalk}``: learn under the paper's protocol.

Runs the chosen methods for ``--runs`` independent runs each (run k of a method uses
``SeedSequence(seed, spawn_key=(k,))``), in ``--workers`` processes, shows progress,
prints the paper's metrics (mean and std over runs) and writes ``runs.csv`` and
``summary.json`` in the output folder. Every hyperparameter of ``bqlmj.config.Config``
is an option (``--alpha``, ``--t-decay``, ...), applied to every chosen method.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from bqlmj import sweep, tasks
from bqlmj.config import DEFAULT_PRESET, PRESETS, Config, default_config, settings
from bqlmj.executor import EXECUTORS, cpus
from bqlmj.methods import names as method_names
from bqlmj.methods import readers as method_readers
from bqlmj.physics import PHYSICS
from bqlmj.record import DEFAULT_VIEWER
from bqlmj.results import summarize

FIXED = {"task", "method", "physics", "preset"}
MAX_RUNS = 1_000_000  # runs x methods in one call: rows are kept in memory for the final sort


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


def _defaults(task: str | None, name: str, chosen: dict[str, Any] | None = None) -> str:
    """A hyperparameter's default as ``train TASK`` would resolve it, for --help: for the
    methods, preset and physics named on the command line (``chosen``), else the task's."""
    if task is None:
        return "per task and method: see python -m bqlmj.train TASK --help"
    chosen = chosen or {}
    methods = chosen.get("method") or tasks.get(task).defaults.train.methods or list(method_names())
    methods = list(method_names()) if "all" in methods else methods
    kw = {"physics": chosen["physics"]} if chosen.get("physics") else {}
    try:
        values = {
            m: getattr(default_config(task, m, preset=chosen.get("preset") or DEFAULT_PRESET, **kw), name)
            for m in methods
        }
    except ValueError:  # a method, preset or physics the run itself will refuse, with its own message
        if not chosen:
            raise
        return _defaults(task, name)
    if len(set(map(repr, values.values()))) == 1:
        return f"{next(iter(values.values()))!r}"
    return ", ".join(f"{m} {v!r}" for m, v in values.items())


def _chosen(argv: list[str]) -> dict[str, Any]:
    """--method, --preset and --physics as named on the command line (for --help's defaults)."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--method", nargs="+")
    pre.add_argument("--preset")
    pre.add_argument("--physics")
    return vars(pre.parse_known_args(argv)[0])


def build_parser(task: str | None = None, chosen: dict[str, Any] | None = None) -> argparse.ArgumentParser:
    """The parser; with ``task`` (the first argument, if it names one) --help shows that
    task's defaults, resolved for the methods, preset and physics in ``chosen``."""
    spec = tasks.get(task) if task in tasks.names() else None

    def per_task(key, show=str):
        if spec:
            return show(getattr(spec.defaults.train, key))
        return "; ".join(f"{t} {show(getattr(tasks.get(t).defaults.train, key))}" for t in tasks.names())

    def methods(ms):
        return " ".join(ms) if ms else "all"

    ap = _Parser(prog="python -m bqlmj.train", description=__doc__.split("\n\n")[0])
    from bqlmj import __version__

    ap.add_argument("--version", action="version", version=f"bqlmj {__version__}")
    ap.add_argument("task", choices=tasks.names(), help="the paper's task")
    ap.add_argument(
        "--method",
        nargs="+",
        metavar="M",
        help=f"methods to run, or all: {', '.join(method_names())} (default: {per_task('methods', methods)})",
    )
    ap.add_argument("--runs", type=_typed(int), help=f"runs per method (default: {per_task('runs')})")
    ap.add_argument("--seed", type=_typed(int), default=0, help="base seed of every run (default: 0)")
    ap.add_argument(
        "--out",
        type=_folder,
        help="output folder (default: runs/TASK__METHOD__SEED__YYYYmmdd-HHMMSS, METHOD being "
        "the method's name or Nmethods)",
    )
    ap.add_argument(
        "--workers",
        type=_typed(int),
        default=os.cpu_count() or 1,
        help=f"parallel processes (default: {os.cpu_count() or 1}, this machine's CPUs)",
    )
    ap.add_argument(
        "--physics",
        choices=PHYSICS,
        help="who computes the dynamics: equations (the paper's closed forms), mujoco "
        "(MuJoCo's accelerations, the paper's integration) or mujoco-native (mj_step) "
        f"(default: {per_task('physics')})",
    )
    ap.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        metavar="NAME",
        help=f"the open choices' values: {', '.join(PRESETS)} (bqlmj/presets/; see README), "
        f"or a preset .json file; every field below still overrides it (default: {DEFAULT_PRESET})",
    )
    ap.add_argument("--force", action="store_true", help="overwrite results already in --out")
    ap.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="where runs execute: local processes, or Ray (pip install 'bqlmj[ray]') (default: local)",
    )
    ap.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="join this Ray cluster (e.g. ray://head:10001 or auto) (default: start a local Ray)",
    )
    ap.add_argument(
        "--resume",
        type=_folder,
        metavar="DIR",
        help="continue an interrupted run in DIR: same command, finished runs are kept",
    )
    ap.add_argument("--no-record", action="store_true", help="do not write the Rerun recording episodes.rrd")
    ap.add_argument("--record-runs", type=_typed(int), default=1, help="record runs 0..K-1 of each method (default: 1)")
    ap.add_argument(
        "--record-every",
        type=_typed(int),
        default=None,
        help="record every N-th learning episode, besides the first and the last "
        f"(default: {per_task('record_every')})",
    )
    ap.add_argument(
        "--connect",
        nargs="?",
        const=DEFAULT_VIEWER,
        metavar="URL",
        help=f"also stream the recording to a running Rerun viewer (default URL: {DEFAULT_VIEWER}, "
        "where `rerun` listens)",
    )
    ap.add_argument(
        "--serve",
        action="store_true",
        help="also serve the recording from this process: a gRPC server (--grpc-port) and a web "
        "viewer (--web-port), up from the start: every run's learning curve as it finishes, then "
        "the recorded episodes (recorded after training); the viewer stays up after the run until "
        "Ctrl-C or --serve-for",
    )
    ap.add_argument(
        "--serve-for",
        type=_typed(float),
        default=None,
        metavar="SECONDS",
        help="with --serve: keep serving this long after the run, then exit (default: until Ctrl-C)",
    )
    ap.add_argument("--grpc-port", type=_typed(int), default=None, help="--serve's gRPC port (default: 9876)")
    ap.add_argument("--web-port", type=_typed(int), default=None, help="--serve's web viewer port (default: 9090)")
    hyper = ap.add_argument_group(
        f"hyperparameters and readings (defaults: the paper's and the {DEFAULT_PRESET} "
        "preset's, per task and method; see README)"
    )
    owned = tasks.own_settings()
    for s in settings().values():
        if s.name in FIXED:
            continue
        kind: Callable[[str], Any] = _parse_bool if s.kind is bool else str if s.kind is str else _typed(s.kind)
        help = s.describe()
        if spec and s.name in owned and spec.name not in owned[s.name][1]:
            help = argparse.SUPPRESS  # another task's setting: parsed, to be refused by name, never listed
        hyper.add_argument(
            "--" + s.name.replace("_", "-"),
            dest=s.name,
            type=kind,
            default=None,
            choices=s.choices,
            metavar=None if s.choices else s.name.upper(),
            help=help
            if help == argparse.SUPPRESS
            else help
            + ("" if "(default:" in help else f" (default: {_defaults(spec.name if spec else None, s.name, chosen)})")
            + (f"; the {spec.name}'s: {', '.join(spec.physics.variants)}" if s.name == "variant" and spec else ""),
        )
    return ap


def resolve(args) -> list[Config]:
    """The configurations of the chosen methods, with overrides; ValueError if invalid."""
    methods = args.method or tasks.get(args.task).defaults.train.methods or list(method_names())
    if "all" in methods:
        methods = list(method_names())
    unknown = [m for m in methods if m not in method_names()]
    if unknown:
        raise ValueError(f"unknown method {unknown[0]!r}; choose from {', '.join(method_names())} or all")
    if len(set(methods)) != len(methods):
        raise ValueError("a method is named twice in --method")
    overrides = {n: getattr(args, n) for n in settings() if n not in FIXED and getattr(args, n) is not None}
    for name in overrides:  # a method's own setting that none of the methods run reads: never stored silently
        readers = method_readers(name)
        if readers is not None and not set(readers) & set(methods):
            raise ValueError(f"{name} is a setting of {', '.join(readers)}; --method runs {', '.join(methods)}")
    physics = args.physics or tasks.get(args.task).defaults.train.physics
    return [default_config(args.task, m, preset=args.preset, physics=physics, **overrides) for m in methods]


def options(args, argv: list[str]) -> sweep.Options:
    """The sweep the command line asks for; ValueError naming the first bad option."""
    configs = resolve(args)
    runs = args.runs if args.runs is not None else tasks.get(args.task).defaults.train.runs
    check_options(args, configs, runs)
    if configs[0].engine.mujoco:
        from bqlmj.mujoco_backend import load_model, model_timestep, variant_model

        c = configs[0]
        load_model(
            c.spec, variant_model(c.spec, c.model_file, c.physics_variant), model_timestep(c.spec, c.physics_variant)
        )
    if args.resume:
        out = args.resume
    else:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        label = configs[0].method if len(configs) == 1 else f"{len(configs)}methods"
        out = args.out or _new_folder(Path("runs") / f"{args.task}__{label}__{args.seed}__{stamp}")
    return sweep.Options(
        configs=tuple(configs),
        runs=runs,
        seed=args.seed,
        out=out,
        resume=bool(args.resume),
        force=args.force,
        workers=args.workers,
        executor=args.executor,
        ray_address=args.ray_address,
        record=not args.no_record,
        record_runs=args.record_runs,
        record_every=args.record_every,
        command=tuple(argv),
        connect=args.connect,
        serve=(args.grpc_port or GRPC_PORT, args.web_port or WEB_PORT) if args.serve else None,
        serve_for=args.serve_for,
    )


def _new_folder(base: Path) -> Path:
    """``base``, or ``base-2``, ``base-3``... : the first that this process creates (two
    sweeps started in the same second get a folder each)."""
    for i in range(1, 10_000):
        out = base if i == 1 else base.with_name(f"{base.name}-{i}")
        try:
            out.mkdir(parents=True)
            return out
        except FileExistsError:
            continue
        except OSError as e:
            raise ValueError(f"cannot make the output folder {out}: {e.strerror or e}") from None
    raise ValueError(f"no free output folder next to {base}")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    for fd, name in ((1, "stdout"), (2, "stderr")):  # a closed stream (2>&-): run on, with nowhere to say it
        if getattr(sys, name) is None:
            try:
                os.fstat(fd)
            except OSError:
                os.dup2(os.open(os.devnull, os.O_WRONLY), fd)
            setattr(sys, name, open(fd, "w", closefd=False))
    try:
        os.getcwd()
    except FileNotFoundError:  # the workers would fail to start, and relative paths mean nothing
        print("bqlmj.train: error: the working folder no longer exists; cd into one that does", file=sys.stderr)
        return 2
    try:
        helping = bool({"-h", "--help"} & set(argv))  # only --help needs each task's resolved defaults
        opts = options(
            build_parser(argv[0] if argv and helping else None, _chosen(argv) if helping else None).parse_args(argv),
            argv,
        )
        if sweep.workers_for(opts) < opts.workers and opts.workers > cpus():
            print(
                f"bqlmj.train: --workers {opts.workers} capped at {sweep.workers_for(opts)}: the CPUs this "
                "process may use",
                file=sys.stderr,
            )
        outcome = sweep.run(opts)
    except (UsageError, ValueError) as e:
        print(f"bqlmj.train: error: {e}", file=sys.stderr)
        return 2
    if outcome.status:
        print(
            f"bqlmj.train: {outcome.message}; {len(outcome.rows)} of {outcome.total} runs finished in "
            f"{outcome.out}; continue with the same options and --resume {outcome.out} in place of --out",
            file=sys.stderr,
        )
        return outcome.status
    meanings = opts.spec.protocol.meanings
    text = (
        format_table(summarize(outcome.rows, outcome.metrics), outcome.metrics)
        + "\n"
        + "mean ± std over the runs of each method, of\n"
        + "\n".join(f"  {m:<12}{meanings[m].format(**opts.configs[0].to_dict())}" for m in outcome.metrics)
        + f"\nresults: {outcome.out / 'runs.csv'}, {outcome.out / 'summary.json'}\n"
    )
    status = _say(text, outcome.out)
    sweep.hold(opts)
    return status


@dataclass(frozen=True)
class Sweep:
    """What ``run`` made: the results folder and its runs (``rows``, sorted as runs.csv);
    ``frame`` and ``curves`` read them as pandas DataFrames (``bqlmj.results.load``,
    ``load_curves``; pandas needed only for these)."""

    out: Path
    rows: list[dict[str, Any]]

    @property
    def frame(self):
        from bqlmj.results import load

        return load(self.out)

    @property
    def curves(self):
        from bqlmj.results import load_curves

        return load_curves(self.out)


def run(
    task: str,
    *,
    methods: list[str] | tuple[str, ...] | None = None,
    runs: int | None = None,
    out: str | Path | None = None,
    seed: int = 0,
    physics: str | None = None,
    preset: str | None = None,
    workers: int = 1,
    record: bool = False,
    **settings: object,
) -> Sweep:
    """Run what ``python -m bqlmj.train`` runs and return its results, from Python::

        from bqlmj.train import run
        sweep = run("cliffwalk", methods=["q", "bq-q"], runs=10, out="runs/cliff", episodes=100)
        sweep.frame.groupby("method")["LE"].mean()

    Every keyword is the command line's option of that name (``t_decay=0.99`` is ``--t-decay
    0.99``), read by the same parser and checks: bad input raises ValueError with the line
    ``train`` prints. ``record`` writes episodes.rrd (off by default here: a notebook seldom wants
    it). Ctrl-C or SIGTERM stops the sweep: RuntimeError naming the folder, whose finished runs
    are kept (``resume=out`` continues it)."""
    argv = [task]
    if methods is not None:
        argv += ["--method", *([methods] if isinstance(methods, str) else methods)]
    for name, given in (("runs", runs), ("out", out), ("physics", physics), ("preset", preset)):
        if given is not None:
            argv += [f"--{name}", str(given)]
    argv += ["--seed", str(seed), "--workers", str(workers)] + ([] if record else ["--no-record"])
    parser = build_parser()
    for name, value in settings.items():
        flag = f"--{name.replace('_', '-')}"
        action = parser._option_string_actions.get(flag)
        if action is not None and action.nargs == 0:  # a switch: force=True is --force
            if not isinstance(value, bool):
                raise ValueError(f"{name} takes True or False, got {value!r}")
            argv += [flag] if value else []
        else:
            argv += [flag, str(value).lower() if isinstance(value, bool) else str(value)]
    try:
        opts = options(parser.parse_args(argv), argv)
        outcome = sweep.run(opts)
    except UsageError as e:
        raise ValueError(str(e)) from None
    if outcome.status:
        raise RuntimeError(f"{outcome.message}; {len(outcome.rows)} of {outcome.total} runs finished in {outcome.out}")
    return Sweep(outcome.out, outcome.rows)


def _say(text: str, out) -> int:
    """The summary on stdout. A reader that left (``| head``) ends it quietly; a stdout that
    cannot be written (a full disk, /dev/full) is one line on stderr; the results are on disk
    either way."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
    except OSError as e:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        print(
            f"bqlmj.train: the summary could not be written to stdout ({e.strerror or e}); the results are in {out}",
            file=sys.stderr,
        )
        return 1
    return 0


GRPC_PORT, WEB_PORT = 9876, 9090  # --serve's defaults


def check_viewer_url(url: str) -> None:
    """ValueError unless ``url`` is a Rerun gRPC URL with a host and a port in 1..65535."""
    from urllib.parse import urlsplit

    ok = url.startswith(("rerun://", "rerun+http://", "rerun+https://"))
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError:  # a port past 65535, or not a number
        ok, port = False, None
    if not ok or not parts.hostname or port is None or not 1 <= port <= 65535:
        raise ValueError(
            f"--connect takes a Rerun gRPC URL with a host and a port in 1..65535, such as "
            f"{DEFAULT_VIEWER}; got {url!r}"
        )


def check_options(args, configs: list[Config], runs: int) -> None:
    """Every option that the configuration does not check; ValueError naming it."""
    if not 1 <= runs <= MAX_RUNS // len(configs):
        raise ValueError(
            f"--runs must be in 1..{MAX_RUNS // len(configs)} for {len(configs)} method(s) "
            f"(at most {MAX_RUNS:,} runs in one call), got {runs}"
        )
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
    if args.serve_for is not None and not (args.serve and 0 <= args.serve_for < float("inf")):
        raise ValueError(f"--serve-for takes a finite number of seconds >= 0, with --serve; got {args.serve_for}")
    if (args.connect or args.serve) and args.no_record:
        raise ValueError("--connect and --serve stream the recording: they do not go with --no-record")
    if args.connect is not None:
        check_viewer_url(args.connect)
        if args.serve:
            raise ValueError("--connect streams to a viewer elsewhere, --serve from this process: choose one")
    for name in ("grpc_port", "web_port"):
        port = getattr(args, name)
        if port is not None and not args.serve:
            raise ValueError(f"--{name.replace('_', '-')} is --serve's port: it goes with --serve")
        if port is not None and not 1 <= port <= 65535:
            raise ValueError(f"--{name.replace('_', '-')} must be a port in 1..65535, got {port}")
    if args.serve and (args.grpc_port or GRPC_PORT) == (args.web_port or WEB_PORT):
        raise ValueError(f"--grpc-port and --web-port must differ, both are {args.grpc_port or GRPC_PORT}")
    if args.resume and (args.force or args.out):
        raise ValueError("--resume DIR names the folder: it goes with neither --out nor --force")


def format_table(summary: dict[str, Any], metrics: tuple[str, ...]) -> str:
    head = f"{'method':<15}" + "".join(f"{m:>22}" for m in metrics)
    lines = [head, "-" * len(head)]
    for method, s in summary.items():
        cells = []
        for m in metrics:
            mean, std = s[m]["mean"], s[m]["std"]
            cells.append(f"{'n/a' if mean is None else f'{mean:.4g}'} ± {'n/a' if std is None else f'{std:.3g}'}")
        lines.append(f"{method:<15}" + "".join(f"{c:>22}" for c in cells))
    return "\n".join(lines)


if __name__ == "__main__":
    status = main()
    # Everything is written, closed and shut down by now (results, recording, workers, Ray).
    # The interpreter's own teardown of the loaded compiled code takes ~1 s more (measured:
    # 0.9 s after a run against 0.3 s after importing numba alone): skip it, so that Ctrl-C
    # ends train within a second.
    import gc

    gc.collect()  # finalize what an error's traceback kept (a pool's locks), so nothing is reported leaked
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
