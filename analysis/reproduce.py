"""Re-run the paper's experiments and write the report: ``python -m analysis.reproduce``.

Runs Tables 1-6 and Figs. 5 and 13 (their numbers: analysis/paper.py), the
learning curves (curves.py), the claims with verdicts (claims.py), the sensitivity to the
paper's open choices (sensitivity.py) and the cart-pole gap readings (cartpole_gap.py),
and writes ``REPRODUCTION.md`` with the CSVs and PNGs into ``--out``. Every
configuration is run once and shared by the scripts that need it; every finished run
is appended to ``--out/runs.jsonl``, and ``--resume`` after Ctrl-C or SIGTERM keeps
them. ``--quick`` uses a
few runs and small budgets (for tests); the default uses the paper's run counts (100
for Examples 1 and 2, 50 for Example 3).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace

from analysis import cartpole_gap, claims, curves, sensitivity
from analysis.store import Context
from analysis.common import atomic, dump_json
from analysis.campaign import check_session, open_store, session_arguments, stopped
from analysis.grid_figure import FIG5, FIG13
from analysis.paper_table import T1, T2, T3, T4, T5, T6
from bqlmj.config import PRESETS
from bqlmj.executor import RUN_FAULTS, Executor
from bqlmj.physics import PHYSICS

TABLES = (T1, T2, T3, T4, T5, T6)
FIGURES = (FIG5, FIG13)


def per_physics_cells(ctx):
    out = [c for t in TABLES for c in t.cells(ctx)] + claims.cells(ctx) + curves.cells(ctx)
    return out + [c for f in FIGURES for c in f.cells(ctx)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.reproduce", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--physics",
        choices=(*PHYSICS, "all"),
        default="equations",
        help="who computes the dynamics, or all three (default: %(default)s)",
    )
    session_arguments(ap, "reproduction")
    ap.add_argument(
        "--compare-presets",
        nargs="*",
        choices=PRESETS,
        default=None,
        metavar="PRESET",
        help="also run the claims under these presets (default: the other two) and show every verdict side by side",
    )
    ap.add_argument(
        "--variant",
        default="",
        metavar="NAME",
        help="a MuJoCo physics variant (bqlmj.variants) for every task that has one of that name, "
        "under --physics mujoco or mujoco-native (python -m analysis.robustness runs them all)",
    )
    ap.add_argument(
        "--skip", nargs="*", default=[], choices=("sensitivity", "gap", "figures", "presets"), help="leave parts out"
    )
    args = ap.parse_args(argv)
    if not check_session(args, "analysis.reproduce"):
        return 2
    if args.variant:
        from bqlmj import tasks, variants

        have = [t for t in tasks.names() if args.variant in tasks.get(t).physics.variants]
        try:
            if not have:
                raise ValueError(f"no task has a physics variant {args.variant!r}")
            for ph in PHYSICS[1:] if args.physics == "all" else (args.physics,):
                for t in have:
                    variants.check(tasks.get(t), args.variant, ph)
        except ValueError as e:
            print(f"analysis.reproduce: error: --variant: {e}", file=sys.stderr)
            return 2
    physics = (PHYSICS[1:] if args.variant else PHYSICS) if args.physics == "all" else (args.physics,)
    base = Context(
        quick=args.quick,
        workers=args.workers,
        out=args.out,
        seed=args.seed,
        executor=args.executor,
        ray_address=args.ray_address,
        runs_fraction=args.runs_fraction,
        preset=args.preset,
        variant=args.variant,
    )
    store = open_store(base, args)
    t0 = time.perf_counter()
    try:
        return _run(args, argv, base, store, physics, t0)
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        return stopped("analysis.reproduce", e, len(store.results), store.journal)


def _run(args, argv, base, store, physics, t0) -> int:
    with Executor(args.workers, args.executor, args.ray_address) as store.executor:
        sections = []
        for ph in physics:
            ctx = replace(base, physics=ph, out=args.out / ph)
            needed = per_physics_cells(ctx)
            if "figures" in args.skip:
                needed = [c for c in needed if c not in {x for f in FIGURES for x in f.cells(ctx)}]
            store.ensure(needed, label=f"{ph} runs")
            sections.append(physics_section(ctx, store, args.skip))
        extra = (
            [claims.across_physics([replace(base, physics=ph) for ph in physics], store)] if len(physics) > 1 else []
        )
        if "presets" not in args.skip:
            others = (
                args.compare_presets if args.compare_presets is not None else [p for p in PRESETS if p != args.preset]
            )
            named = {p: replace(base, physics="equations", preset=p, variant="") for p in (args.preset, *others)}
            store.ensure([c for ctx in named.values() for c in claims.cells(ctx)], label="preset runs")
            extra.append(
                claims.across(
                    named,
                    store,
                    "The claims under each preset (equations physics)",
                    "The same claims, seeds and run counts under each preset of the open choices. `fitted`: the claim "
                    'compares rows the preset was fitted on. "depends" says whether the verdict, read as if held '
                    "out, changes with the preset: a claim that holds under all of them does not rest on the open "
                    "choices.",
                )
            )
        if "sensitivity" not in args.skip:
            plain = replace(base, variant="")  # the open choices are studied on the paper's physics
            store.ensure(sensitivity.cells(plain), label="sensitivity runs")
            extra.append(sensitivity.report(replace(plain, out=args.out / "equations"), store))
        if "gap" not in args.skip:
            plain = replace(base, variant="")
            store.ensure(cartpole_gap.cells(plain), label="cart-pole gap runs")
            extra.append(cartpole_gap.report(replace(plain, out=args.out / "equations"), store))
    wall = time.perf_counter() - t0
    from analysis.plan import load as load_plan

    plan = load_plan()
    head = [
        "# Reproduction of Wang, Li & Lin (2013), Tables 1-6 and Figs. 5, 13\n",
        *(
            [
                f"**Smoke test (`--quick`): a few runs per cell and small budgets (the cart-pole capped at a few "
                f"dozen trials). It shows that every table, figure and claim runs end to end; it is not evidence, "
                f"and every verdict reads `{claims.SMOKE}`.**\n"
            ]
            if args.quick
            else []
        ),
        f"**Exploratory**: not the confirmatory plan's run (`python -m analysis.confirm`; plan sha256 "
        f"`{plan.sha256[:16]}…`): its verdicts use the earlier rule of `analysis/stats.py`'s first part.\n",
        f"Command: `python -m analysis.reproduce {' '.join(argv if argv is not None else sys.argv[1:])}`  ",
        f"Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; machine: {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; workers {args.workers}; "
        f"wall time {wall:.0f} s ({store.wall:.0f} s running {len(store.results) - store.resumed} runs"
        + (f"; {store.resumed} more taken from the journal (runs.jsonl) of an earlier session" if store.resumed else "")
        + ").  ",
        f"Runs per cell: {'quick mode' if args.quick else 'the paper’s (100 cliff, 100 mountain car, 50 cart-pole)'}"
        f"{f' x {args.runs_fraction}' if args.runs_fraction != 1 and not args.quick else ''}; "
        f"seed {args.seed}; run k of every cell uses SeedSequence(seed, spawn_key=(k,)); preset "
        f"`{args.preset}` (bqlmj/presets/{args.preset}.json)"
        f"{f'; physics variant `{args.variant}` (bqlmj.variants) wherever a task has it' if args.variant else ''}.\n",
    ]
    atomic(args.out / "REPRODUCTION.md", "\n".join(head + sections + extra))
    dump_json(args.out / "timing.json", {"wall_s": wall, "running_s": store.wall, "runs": len(store.results)})
    print(f"report: {args.out / 'REPRODUCTION.md'} ({wall:.0f} s)")
    return 0


def physics_section(ctx, store, skip) -> str:
    parts = [f"## Physics: {ctx.physics}\n"]
    claim_text, _ = claims.report(ctx, store)
    parts.append(claim_text)
    for t in TABLES:
        parts.append(t.report(ctx, store)[0])
    if "figures" not in skip:
        parts += [f.report(ctx, store) for f in FIGURES]
    parts.append(curves.report(ctx, store))
    return "\n".join(parts)


if __name__ == "__main__":
    sys.exit(main())
