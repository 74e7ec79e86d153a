"""Physics compared claim by claim: ``python -m analysis.physics_delta [EQUATIONS_DIR MUJOCO_DIR]``.

For every physics-dependent shift claim of the plan (the mountain car's and the cart-pole's; the
cliff walk has no physics): e on the equations, e on MuJoCo (``mujoco-native``), and the interval
of Delta e = e_MuJoCo - e_equations (``stats.confirmatory.delta_effect``), read from the two
confirmatory runs' journals (their compact ``runs.jsonl.gz``). Each claim takes the first n runs of
each arm on both physics, n the fewer the two runs drew for it (a claim decided at an early look
on one physics drew fewer there); run k of an arm carries the same seed on both, so the runs are
paired. Intervals at 1 - alpha/m over the table's m claims (Bonferroni). physics-invariant: the
interval lies inside +-margin; differs: it excludes 0.

Writes ``physics_delta.md`` and ``physics_delta.csv`` into --out (default: the MuJoCo run's folder).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from analysis.store import Context, Store, has_physics, key
from analysis.common import atomic, flat_row, fmt, shown, write_csv
from analysis.plan import PLAN
from analysis.plan import load as load_plan
from analysis.stats.confirmatory import CHANGE_VERDICTS_V4, delta_effect, relative_change, z_of

REPORT = Path(__file__).parent / "report"
EQUATIONS, MUJOCO = REPORT, REPORT / "mujoco-native"


def journal_store(folder: Path, physics: str, plan, quick: bool = False) -> Store:
    """The runs of a confirmatory run's folder (its compact journal and any working one)."""
    ctx = Context(physics=physics, quick=quick, out=folder, seed=plan.seed, preset=plan.doc["preset"])
    return Store.read_only(ctx, folder)


def compare(plan, eq: Store, mj: Store) -> list[dict]:
    """One row per physics-dependent shift claim: e on each physics and Delta e with its verdict."""
    claims = [c for c in plan.claims if has_physics(c.task) and c.kind == "shift" and c.testable]
    z = z_of(plan.test["alpha"], len(claims))
    rows = []
    for c in claims:
        cells = {}
        for name, store in (("eq", eq), ("mj", mj)):
            ctx = store.ctx
            cells[name] = (ctx.cell(c.task, c.a, runs=0, **c.a_over), ctx.cell(c.task, c.b, runs=0, **c.b_over))
        n = min(s.drawn(cell) for s, pair in ((eq, cells["eq"]), (mj, cells["mj"])) for cell in pair)
        if n == 0:  # no runs of this claim in one of the folders: nothing to compute (main refuses it)
            rows.append({"id": c.id, "claim": c.text(), "m": len(claims), "n": (0, 0), "verdict": "inconclusive"})
            continue

        def metric(store, cell):
            return np.array([store.results[key(cell, k)][c.metric] for k in range(n)], dtype=float)

        arms = (*(metric(eq, x) for x in cells["eq"]), *(metric(mj, x) for x in cells["mj"]))
        if "change_margin" in plan.rule:  # plan v4: the change rule with a margin relative to the base effect
            bounds = tuple(plan.doc["bounds"].get(c.metric, ()))
            r = relative_change(
                *arms,
                plan.best[c.metric],
                z,
                plan.rule["change_margin"],
                plan.knife_edge,
                bounds,
                plan.rule["at_bound"],
            )
        else:
            r = delta_effect(*arms, plan.best[c.metric], z, plan.rule["margin"], plan.test["n_boot"])
        rows.append({"id": c.id, "claim": c.text(), "m": len(claims), **r})
    return rows


def relative_report(rows: list[dict], plan, eq_dir: Path, mj_dir: Path) -> str:
    """Plan v4's table: each claim's change from the equations (the base) to MuJoCo."""
    rel = plan.rule["change_margin"]
    counts = {v: sum(r["verdict"] == v for r in rows) for v in CHANGE_VERDICTS_V4}
    lines = [
        "# The claims on MuJoCo against the equations\n",
        f"Plan `{plan.path.name}` sha256 `{plan.sha256}`. e on the equations (`{eq_dir}`, the base) and on MuJoCo's "
        f"`mujoco-native` (`{mj_dir}`), the same seeds, run k paired with run k; Delta e = e_MuJoCo - e_equations. "
        f"Every interval at 1 - {fmt(plan.test['alpha'])}/{len(rows)} (Bonferroni over the table's claims, z = "
        f"{fmt(rows[0]['z'], 3) if rows else 'n/a'}), from the delta method's paired sds (closed form). The rule "
        f"(`stats.confirmatory.relative_verdicts`, margin M = {fmt(rel)} x the base's e): no base effect (the "
        "equations' e does not exclude 0), reversed, vanished (Delta e < 0 shown and MuJoCo's e inside ±M), "
        f"unchanged (Delta e inside ±M: losing {fmt(rel)} of the effect is excluded), weakened (Delta e < 0 shown), "
        "strengthened, else inconclusive. Holds: MuJoCo's own e excludes 0. Power (simulated by the rule at "
        "the claim's own sds): of 'unchanged' if the effect is kept (Delta e = 0), of 'vanished or reversed' if "
        "it is lost (Delta e = -e_base). Distance: to the nearest boundary in sd units; ‡ knife-edge.\n",
        f"Of {len(rows)} physics-dependent claims: {', '.join(f'{k} {v}' for k, v in counts.items() if v)}; "
        f"holds on MuJoCo: {sum(bool(r['holds']) for r in rows)}.\n",
        "| id | claim | runs (A, B) | e, equations [interval] | e, MuJoCo [interval] | holds | Delta e [interval] "
        "| ±M | power kept, lost | distance | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        iv = lambda ci: f"[{fmt(ci[0], 3)}, {fmt(ci[1], 3)}]"  # noqa: E731
        lines.append(
            f"| {r['id']} | {r['claim']} | {r['n'][2]}, {r['n'][3]} | {fmt(r['e_base'], 3)} {iv(r['base_ci'])} | "
            f"{fmt(r['e_changed'], 3)} {iv(r['changed_ci'])} | {'yes' if r['holds'] else 'no'} | "
            f"{fmt(r['delta'], 3)} {iv(r['ci'])} | {fmt(rel * r['e_base'], 2)} | "
            f"{fmt(r['power_kept'], 2)}, {fmt(r['power_lost'], 2)} | {fmt(r['distance'], 2)} | "
            f"**{r['verdict']}**{' ‡ knife-edge' if r['knife_edge'] else ''} |"
        )
    return "\n".join(lines) + "\n"


def report(rows: list[dict], plan, eq_dir: Path, mj_dir: Path) -> str:
    if "change_margin" in plan.rule:
        return relative_report(rows, plan, eq_dir, mj_dir)
    counts = {v: sum(r["verdict"] == v for r in rows) for v in ("physics-invariant", "differs", "inconclusive")}
    lines = [
        "# The claims on MuJoCo against the equations\n",
        f"Plan `{plan.path.name}` sha256 `{plan.sha256}`. e on the equations (`{eq_dir}`) and on MuJoCo's "
        f"`mujoco-native` (`{mj_dir}`), the same seeds, run k paired with run k; Delta e = e_MuJoCo - "
        f"e_equations with its interval at 1 - 0.05/{len(rows)} (z = {fmt(rows[0]['z'], 3) if rows else 'n/a'}). "
        f"physics-invariant: the interval inside ±{plan.rule['margin']}; differs: it excludes 0.\n",
        f"Of {len(rows)} physics-dependent claims: {counts}.\n",
        "| id | claim | runs (A, B) | e, equations | e, MuJoCo | Delta e [interval] | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lo, hi = r["ci"]
        lines.append(
            f"| {r['id']} | {r['claim']} | {r['n'][0]}, {r['n'][1]} | {fmt(r['e_eq'], 3)} | {fmt(r['e_mj'], 3)} | "
            f"{fmt(r['delta'], 3)} [{fmt(lo, 3)}, {fmt(hi, 3)}] | **{r['verdict']}** |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.physics_delta", description=__doc__.split("\n\n")[0])
    ap.add_argument("equations", nargs="?", type=Path, default=EQUATIONS, help="the equations' run (%(default)s)")
    ap.add_argument("mujoco", nargs="?", type=Path, default=MUJOCO, help="the mujoco-native run (%(default)s)")
    ap.add_argument("--plan", type=Path, default=PLAN, help="the plan both ran (default: analysis/plan.toml)")
    ap.add_argument("--out", type=Path, default=None, help="where the table goes (default: the MuJoCo run's folder)")
    ap.add_argument("--quick", action="store_true", help="the two runs are analysis.confirm --quick's (smoke tests)")
    args = ap.parse_args(argv)
    try:
        plan = load_plan(args.plan)
    except ValueError as e:
        print(f"analysis.physics_delta: error: {e}", file=sys.stderr)
        return 2
    for folder in (args.equations, args.mujoco):
        stamp = folder / "plan.sha256"
        if not stamp.exists() or stamp.read_text().strip() != plan.sha256:
            print(f"analysis.physics_delta: error: {folder} holds no run of plan {plan.sha256[:16]}", file=sys.stderr)
            return 2
    try:
        rows = _checked_rows(args, plan)
    except ValueError as e:
        print(f"analysis.physics_delta: error: {e}", file=sys.stderr)
        return 2
    out = args.out or args.mujoco
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "physics_delta.csv", [flat_row(r) for r in rows])
        atomic(out / "physics_delta.md", report(rows, plan, shown(args.equations), shown(args.mujoco)))
    except OSError as e:  # --out at a file, a read-only folder, a full disk
        print(f"analysis.physics_delta: error: {e.filename or out}: {e.strerror or e}", file=sys.stderr)
        return 2 if (e.filename and Path(e.filename).exists() and not Path(e.filename).is_dir()) else 1
    print(f"physics compared: {shown(out / 'physics_delta.md')}")
    return 0


def _checked_rows(args, plan) -> list[dict]:
    """The table's rows, after the checks that keep a wrong pair of folders from reading as a table
    of "inconclusive" with 0 runs: two folders, each a journal of the plan on its own physics, with
    runs of every claim (a --quick mismatch holds none of the plan's cells)."""
    if args.equations.resolve() == args.mujoco.resolve():
        raise ValueError(f"the equations' and MuJoCo's runs are one folder ({args.equations})")
    stores = []
    for folder, physics in ((args.equations, "equations"), (args.mujoco, "mujoco-native")):
        store = journal_store(folder, physics, plan, args.quick)  # ValueError: a cut or damaged journal
        if not any(cell.physics == physics for cell, _ in store.results):
            found = sorted({cell.physics for cell, _ in store.results}) or ["no run at all"]
            raise ValueError(f"{folder} holds no {physics} runs ({', '.join(found)}): are the folders swapped?")
        stores.append(store)
    rows = compare(plan, *stores)
    empty = [r["id"] for r in rows if min(r["n"][2:] if len(r["n"]) == 4 else r["n"]) == 0]
    if empty:
        quick = "a --quick run's" if not args.quick else "the plan's full runs, not a --quick run's"
        raise ValueError(f"no runs of {empty[0]} in both folders: are they {quick}?")
    return rows


if __name__ == "__main__":
    sys.exit(main())
