"""``python -m analysis.survival``'s command line: its modes (design, campaign, quick) and its files."""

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
from analysis.common import atomic, dump_json, flat_row, runs_table, shown, write_csv
from analysis.store import Store
import analysis.survival
from analysis.survival.cells import contexts, selected
from analysis.survival.decide import run_looks, bootstrap_agreement
from analysis.survival.design import pilot, design, pilot_of
from analysis.survival.plan import PLAN, OUT, MUJOCO, load
from analysis.survival.report import figure, report
from bqlmj.executor import RUN_FAULTS, Executor


def main(argv=None) -> int:
    """The command line: 0 done, 2 for a bad input, 1 if a file cannot be written, 130 when
    interrupted (the journal keeps every finished run)."""
    return guarded_main("analysis.survival", _main, argv)


def _main(argv) -> int:
    prog = "analysis.survival"
    ap = argparse.ArgumentParser(
        prog=f"python -m {prog}", description=(analysis.survival.__doc__ or "").split("\n\n")[0]
    )
    ap.add_argument("--plan", type=Path, default=PLAN, help="the campaign's plan (default: analysis/survival.toml)")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where the report goes (default: analysis/report/survival; --design: survival-design/; "
        "--quick: survival-quick/)",
    )
    mode_group = ap.add_mutually_exclusive_group()
    mode_group.add_argument("--design", action="store_true", help="set the runs per row: design.json and [runs]")
    mode_group.add_argument("--quick", action="store_true", help="a smoke test: two rows, a few runs, into scratch")
    ap.add_argument("--pilot", type=Path, help="with --design: reuse this design.json's pilot instead of running one")
    execution_arguments(ap, seed=False)  # plan v4's seed pairs the runs with the borrowed ones
    plan_session_arguments(ap)
    args = ap.parse_args(argv)
    try:
        s = load(args.plan)
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    if args.pilot and not args.design:
        print(f"{prog}: error: --pilot is for --design", file=sys.stderr)
        return 2
    mode = "design" if args.design else "quick" if args.quick else "campaign"
    args.out = args.out or {"design": Path("survival-design"), "quick": Path("survival-quick")}.get(mode, OUT)
    if args.workers < 1:
        print(f"{prog}: error: --workers must be >= 1", file=sys.stderr)
        return 2
    frozen = s.frozen_in()
    if mode == "campaign":
        missing = [r.id for r in s.rows if r.id not in s.runs]
        if missing:
            print(f"{prog}: error: {args.plan} has no [runs] for {missing[0]}: run --design first", file=sys.stderr)
            return 2
        if refused_unfrozen(args, frozen, prog):
            return 2
    made_by = s.sha256 if mode != "design" else f"pilot-seed-{s.test['pilot_seed']}"
    ctxs = contexts(s, quick=mode == "quick", workers=args.workers)
    for ctx in ctxs.values():
        ctx.out = args.out
    store = stamped_store(args, ctxs[MUJOCO], made_by, prog)
    if store is None:
        return 2
    if mode != "quick":
        for physics, ctx in ctxs.items():
            folder, sha = s.folder(physics), s.base.sha256
            stamp = folder / "plan.sha256"
            if not (folder / "runs.jsonl.gz").is_file() or not stamp.is_file() or stamp.read_text().strip() != sha:
                print(
                    f"{prog}: error: {folder} holds no compact journal of the base plan (sha256 {sha[:16]})",
                    file=sys.stderr,
                )
                return 2
            try:
                store.borrow(Store.read_only(ctx, folder))
            except ValueError as e:
                print(f"{prog}: error: {e}", file=sys.stderr)
                return 2
    if mode == "design":
        try:
            pilots = pilot_of(args.pilot) if args.pilot else pilot(s, ctxs)
        except ValueError as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 2
        d = design(s, store, pilots, ctxs)
        dump_json(args.out / "design.json", d)
        atomic(args.out / "runs.toml", runs_table(d) + "\n")
        cut = [c for c in d["cells"] if c["limit"]]
        print(
            f"design: {args.out / 'design.json'}; [runs] in {args.out / 'runs.toml'}; {len(cut)} of {len(d['cells'])} "
            f"rows limited; {d['cpu_seconds'] / 3600:.1f} of {d['budget_cpu_seconds'] / 3600:.1f} CPU-hours at most"
        )
        return 0
    campaign = Campaign(args.out / "session.json", store, args.resume, args.workers)
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            rows = run_looks(s, ctxs, store, mode == "quick")
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        return campaign.stop(prog, e)
    made = campaign.end("finished")
    by_id = {r.id: r for r in selected(s, mode == "quick")}
    rows = [
        {
            **r,
            "m": s.m(r["family"]),
            "bootstrap_agrees": bootstrap_agreement(
                s, ctxs, store, by_id[f"{r['id']} @ {r['variant']}"], r, mode == "quick"
            ),
        }
        for r in rows
    ]
    write_csv(args.out / "survival.csv", [flat_row(r) for r in rows])
    figure(rows, args.out / "survival.png")
    design_file = args.out / "design.json"  # the design the plan's [runs] came from, kept beside the report
    planned = {}
    if design_file.is_file():
        planned = {(c["id"], c["variant"]): c for c in json.loads(design_file.read_text())["cells"]}
    again = [
        *(["--plan", shown(args.plan)] if args.plan != PLAN else []),
        *(["--out", shown(args.out)] if args.out != OUT else []),
    ]
    again += ["--quick"] * (mode == "quick") + ["--resume"]  # what rewrites this page: the same bytes on any machine
    atomic(args.out / "survival.md", report(s, rows, made, again, frozen, mode == "quick", planned))
    print(f"report: {args.out / 'survival.md'}")
    return 0
