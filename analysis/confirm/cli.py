"""``python -m analysis.confirm``'s command line: the plan and the folder checked, the session run
look by look (resumable, on local processes or Ray), and its files written."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import analysis.confirm
from analysis.campaign import Campaign, execution_arguments, guarded_main, refused_unfrozen, stamped_store
from analysis.store import Context
from analysis.common import atomic, dump_json, flat_row, write_csv
from analysis.confirm.allocate import allocate
from analysis.confirm.kinds import counts, decide_claims, decide_trends
from analysis.confirm.ledger import LEDGER, append_ledger, ledger_problem, read_ledger
from analysis.confirm.report import TREND_VERDICTS, against_problem, agreement, digest, report, uniform
from analysis.confirm.session import Session
from analysis.plan import PLAN
from analysis.plan import load as load_plan
from bqlmj.executor import RUN_FAULTS, Executor


def main(argv=None) -> int:
    """The command line (see ``--help``): 0 done, 2 for a bad input, 1 if a file cannot be
    written (a full disk), 130 when interrupted (the journal keeps every finished run)."""
    return guarded_main("analysis.confirm", _main, argv)


def _main(argv) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m analysis.confirm", description=(analysis.confirm.__doc__ or "").split("\n\n")[0]
    )
    ap.add_argument("--plan", type=Path, default=PLAN, help="the plan (default: analysis/plan.toml)")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where the report goes (default: confirmation/; --exploratory: exploration/; --quick: confirm-quick/)",
    )
    ap.add_argument(
        "--exploratory",
        action="store_true",
        help="the plan's claims on the exploratory seed at the paper's run counts: power.csv",
    )
    ap.add_argument("--quick", action="store_true", help="a smoke test: a few runs, small budgets, into scratch")
    ap.add_argument("--physics", default=None, help="re-run the plan on another physics (default: the plan's)")
    ap.add_argument(
        "--paper-runs",
        action="store_true",
        help="the paper's run counts (100, 100, 50) in place of the plan's: for a costlier physics",
    )
    execution_arguments(ap, seed=False)  # the plan's sha256 is the seed
    ap.add_argument("--resume", action="store_true", help="keep the runs journaled in --out by an interrupted run")
    ap.add_argument("--force", action="store_true", help="start anew in an --out that holds a run")
    ap.add_argument(
        "--ledger",
        type=Path,
        default=None,
        help="the ledger a confirmatory run appends to (default: analysis/report/ledger.csv; "
        "--quick: the --out folder's)",
    )
    ap.add_argument(
        "--against",
        type=Path,
        default=None,
        metavar="DIR",
        help="a folder with another run's claims.csv and trends.csv (e.g. analysis/report, the "
        "equations): the report adds where their verdicts agree and where they differ",
    )
    ap.add_argument(
        "--allow-unfrozen",
        action="store_true",
        help="run a confirmatory run under a plan that is not committed as it is (labelled so)",
    )
    args = ap.parse_args(argv)
    prog = "analysis.confirm"
    try:
        plan = load_plan(args.plan)
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    mode = "quick" if args.quick else "exploratory" if args.exploratory else "confirmatory"
    args.out = args.out or Path({"quick": "confirm-quick", "exploratory": "exploration"}.get(mode, "confirmation"))
    physics = args.physics or plan.physics[0]
    from bqlmj.physics import PHYSICS

    if physics not in PHYSICS or args.workers < 1:
        print(f"{prog}: error: --physics must be one of {', '.join(PHYSICS)} and --workers >= 1", file=sys.stderr)
        return 2
    frozen = plan.frozen_in()
    if mode == "confirmatory" and refused_unfrozen(args, frozen, prog):
        return 2
    ledger = args.ledger or (args.out / "ledger.csv" if mode == "quick" else LEDGER)
    problem = ledger_problem(ledger) or against_problem(args.against)
    if problem:
        print(f"{prog}: error: {problem}", file=sys.stderr)
        return 2
    # What the runs depend on: the plan's hash fixes the seed, except for the exploratory runs (its seed).
    made_by = plan.sha256 if mode != "exploratory" else f"exploratory-seed-{plan.test['exploratory_seed']}"
    seed = plan.test["exploratory_seed"] if mode == "exploratory" else plan.seed
    ctx = Context(
        physics=physics,
        quick=mode == "quick",
        workers=args.workers,
        out=args.out,
        seed=seed,
        executor=args.executor,
        ray_address=args.ray_address,
        preset=plan.doc["preset"],
    )
    session = Session(plan, ctx, mode, args.paper_runs)
    store = stamped_store(args, ctx, made_by, prog)
    if store is None:
        return 2

    campaign = Campaign(args.out / "session.json", store, args.resume, args.workers)  # every part, on record

    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            claims = decide_claims(session, store, label=f"{mode} runs")
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        return campaign.stop(prog, e)
    ran = store.resumed < len(store.results)
    made = campaign.end("finished")
    wall = campaign.here["wall_s"]
    trends = decide_trends(session, store)
    dump_json(args.out / "digest.json", digest(store))
    write_csv(args.out / "claims.csv", uniform([flat_row(r) for r in claims]))
    write_csv(args.out / "trends.csv", uniform([flat_row(r) for r in trends]))
    if mode == "exploratory":
        alloc = allocate(session, claims, trends, args.workers)
        write_csv(
            args.out / "power.csv",
            [
                {
                    "id": r["id"],
                    "family": r["family"],
                    "m": r["m"],
                    "paper_e": r.get("paper_e"),
                    "effect": r.get("effect", r.get("tau")),
                    "power_at_paper_runs": r.get("power"),
                    "runs_needed": r.get("runs_needed", ""),
                    "seconds_per_run": r.get("seconds_per_run", ""),
                    "verdict": r["verdict"],
                    "plan_runs": alloc["runs"][r["id"]],
                }
                for r in claims + trends
            ],
        )
        dump_json(args.out / "allocation.json", alloc)
    row = {
        "date": made["parts"][0]["start"],
        "plan_sha256": plan.sha256,
        "frozen_in": frozen or "",
        "seed": seed,
        "physics": physics + (" (paper's runs)" if args.paper_runs else ""),
        "claims": len(claims),
        **counts(claims),
        "trends": len(trends),
        **{f"trends_{v.replace(' ', '_')}": sum(t["verdict"] == v for t in trends) for v in TREND_VERDICTS},
        "wall_s": made["wall_s"],
    }
    done = args.out / "ledger.done"  # one row per run: a report regenerated from a finished journal adds none
    if mode != "exploratory" and not (done.exists() and not ran):
        append_ledger(ledger, row)
        atomic(done, f"{ledger}\n")
    text = report(
        session, store, claims, trends, argv, made, frozen, read_ledger(ledger) if mode != "exploratory" else []
    )
    if args.against is not None:
        text += "\n" + agreement(claims + trends, args.against)
    atomic(args.out / ("EXPLORATORY.md" if mode == "exploratory" else "REPRODUCTION.md"), text)
    print(f"report: {args.out} ({wall:.0f} s)")
    return 0
