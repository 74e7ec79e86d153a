"""``python -m analysis.robustness``'s command line: the study's modes (design, study, quick) and its files."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from analysis.campaign import (
    Campaign,
    execution_arguments,
    guarded_main,
    plan_session_arguments,
    refused_unfrozen,
    stamped_store,
)
from analysis.common import atomic, dump_json, runs_table, write_csv
from analysis.drift import drift
import analysis.robustness
from analysis.robustness.cells import context, needed, base_store
from analysis.robustness.decide import decide
from analysis.robustness.design import pilot_factors, pilot_cells, design
from analysis.robustness.plan import PLAN, OUT, load
from analysis.robustness.report import csv_row, figure, report
from bqlmj.executor import RUN_FAULTS, Executor


def main(argv=None) -> int:
    """The command line: 0 done, 2 for a bad input, 1 if a file cannot be written, 130 when
    interrupted (the journal keeps every finished run)."""
    return guarded_main("analysis.robustness", _main, argv)


def _main(argv) -> int:
    prog = "analysis.robustness"
    ap = argparse.ArgumentParser(
        prog=f"python -m {prog}", description=(analysis.robustness.__doc__ or "").split("\n\n")[0]
    )
    ap.add_argument(
        "--plan", type=Path, default=PLAN, help="the study's plan (default: analysis/archive/plan-v3/robustness.toml)"
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where the report goes (default: analysis/archive/plan-v3/report/robustness; "
        "--design: robustness-design/; --quick: robustness-quick/)",
    )
    ap.add_argument(
        "--design",
        action="store_true",
        help="set the runs per cell (the cost pilot and the allocator): design.json and the [runs] table",
    )
    ap.add_argument("--quick", action="store_true", help="a smoke test: a few cells and runs, into scratch")
    execution_arguments(ap, seed=False)  # plan v3's seed pairs the runs with the base's
    plan_session_arguments(ap)
    args = ap.parse_args(argv)
    try:
        study = load(args.plan)
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    if args.design and args.quick:
        print(f"{prog}: error: --design and --quick are two modes: run them one at a time", file=sys.stderr)
        return 2
    mode = "design" if args.design else "quick" if args.quick else "study"
    args.out = args.out or {"design": Path("robustness-design"), "quick": Path("robustness-quick")}.get(mode, OUT)
    if args.workers < 1:
        print(f"{prog}: error: --workers must be >= 1", file=sys.stderr)
        return 2
    frozen = study.frozen_in()
    if mode == "study":
        if (
            not study.runs
            or set(study.runs) != {c.id for c in study.claims}
            or any(set(study.runs[c.id]) != set(study.variants[c.task]) for c in study.claims)
        ):
            print(f"{prog}: error: {args.plan} has no [runs] for every cell: run --design first", file=sys.stderr)
            return 2
        if refused_unfrozen(args, frozen, prog):
            return 2
    made_by = study.sha256 if mode != "design" else f"pilot-seed-{study.test['pilot_seed']}"
    seed = study.test["pilot_seed"] if mode == "design" else None
    ctx = context(study, quick=mode == "quick", seed=seed, workers=args.workers)
    ctx.out = args.out
    store = stamped_store(args, ctx, made_by, prog)
    if store is None:
        return 2
    base = None
    if mode != "quick":
        try:
            base = base_store(study, context(study))
        except (OSError, ValueError) as e:
            print(f"{prog}: error: the base's journal in {study.base_dir}: {e}", file=sys.stderr)
            return 2
        if mode == "study":
            store.borrow(base)
    campaign = Campaign(args.out / "session.json", store, args.resume, args.workers)
    cells = pilot_cells(study, ctx) if mode == "design" else needed(study, ctx, mode == "quick")
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            store.ensure(cells, label=f"{mode} runs")
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        return campaign.stop(prog, e)
    made = campaign.end("finished")
    if mode == "design":
        d = design(study, base, pilot_factors(study, store, ctx), context(study))
        dump_json(args.out / "design.json", d)
        atomic(args.out / "runs.toml", runs_table(d) + "\n")
        cut = [c for c in d["cells"] if c["limit"] == "budget"]
        print(
            f"design: {args.out / 'design.json'}; [runs] in {args.out / 'runs.toml'}; {len(cut)} of "
            f"{len(d['cells'])} cells cut; {d['base_cpu_seconds'] + d['variant_cpu_seconds']:.0f} of "
            f"{d['budget_cpu_seconds']:.0f} CPU-s"
        )
        return 0
    rows = decide(study, ctx, store, mode == "quick")
    drifts = drift(mode == "quick")
    write_csv(args.out / "robustness.csv", [csv_row(r) for r in rows])
    write_csv(args.out / "drift.csv", drifts)
    figure(rows, args.out / "robustness.png")
    planned = json.loads((args.out / "design.json").read_text()) if (args.out / "design.json").is_file() else {}
    cells = {(c["id"], c["variant"]): c for c in planned.get("cells", [])}
    atomic(args.out / "robustness.md", report(study, rows, drifts, made, argv, frozen, mode == "quick", cells))
    print(f"report: {args.out / 'robustness.md'}")
    return 0
