"""What a confirmatory session writes: ``REPRODUCTION.md`` (its verdict tables, how to read them, its
parts, the ledger and Tables 1-6), the digest of its runs, and its verdicts beside the exploratory
runs, the previous plan's and another run's."""

from __future__ import annotations

import csv
import json
import os
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING

from analysis.common import fmt
from analysis.confirm.kinds import TREND, counts, interval, kind
from analysis.confirm.ledger import ledger_lines
from analysis.plan import Plan
from analysis.stats.confirmatory import DECIDED, obf_bounds, z_of

if TYPE_CHECKING:
    from analysis.confirm.session import Session


def table_lines(rows: list[dict], families: dict, plan: Plan) -> list[str]:
    """A table per family of the claims' rows, each row's columns by its claim's kind."""
    alpha = plan.test["alpha"]
    by_id = {c.id: c for c in plan.claims}
    out = []
    for fam, title in families.items():
        mine = [r for r in rows if r["family"] == fam and r["id"] in by_id]
        if not mine:
            continue
        m = mine[0]["m"]
        looks = mine[0].get("looks", 1)
        out += [
            f"### Family `{fam}`: {title}\n",
            f"m = {m} tests; every interval at 1 - {fmt(alpha)}/{m}"
            + (
                f", repeated at {looks} looks (O'Brien-Fleming z "
                + ", ".join(fmt(z, 3) for z in obf_bounds(alpha / m, looks))
                + ")"
                if looks > 1
                else f" (z = {fmt(z_of(alpha, m), 3)})"
            )
            + ". † the paper's own e lies inside the no-effect margin"
            + ("; ‡ knife-edge (see How to read)" if plan.knife_edge else "")
            + ".\n",
            "| id | claim | paper: A / B, e ± se | ours: e [interval] | ours - paper [interval] | mean A - B | "
            "runs (NaN), look | power | MDE | distance (sd) | verdict |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in mine:
            nan = r.get("nan", (0, 0))
            runs = f"{r['n'][0]}, {r['n'][1]}" + (f" ({nan[0]}, {nan[1]})" if any(nan) else "")
            runs += f"; {r.get('look', 1)} of {r.get('looks', 1)}"
            verdict = r["verdict"]
            if r.get("reason"):
                verdict += f" ({r['reason']})"
            elif verdict == "not testable here" and r.get("bound") is not None:
                verdict += f" (both at {fmt(r['bound'])})"
            if r.get("paper_small"):
                verdict += " †"
            if r.get("knife_edge"):
                verdict += " ‡ knife-edge"
            paper, eff, diff, verdict = kind(by_id[r["id"]]).cells(r, verdict)
            out.append(
                f"| {r['id']} | {r['claim']} | {paper} | {eff} | {diff} | {fmt(r['mean_diff'])} | {runs} | "
                f"{fmt(r.get('power'), 2)} | {fmt(r.get('mde'), 3)} | {fmt(r.get('distance'), 2)} | **{verdict}** |"
            )
        out.append(
            "\n\\* the paper prints no Std. for this column: its se takes our runs' spread (the plan's proxy).\n"
        )
    return out


def trend_lines(rows: list[dict]) -> list[str]:
    out = [
        "| id | claim | tau [interval] | runs per grid cell | distance (sd) | verdict |",
        "|---|---|---|---|---|---|",
    ]
    out += [TREND.row(r) for r in rows]
    return out + [""]


def bqsa_lines(rows: list[dict]) -> list[str]:
    by = {r["id"]: r for r in rows}
    out = ["| claim | Eq. (3) (primary): e [interval], verdict | Eq. (9): e [interval], verdict |", "|---|---|---|"]
    for r in rows:
        if r["family"] != "bqsa-eq9":
            continue
        primary = by.get(r["id"].replace("-eq9", ""))
        if primary is None:
            continue
        cell = lambda x: f"{fmt(x['effect'], 3)} {interval(x['ci'])}, **{x['verdict']}**"  # noqa: E731
        out.append(f"| {primary['claim']} | {cell(primary)} | {cell(r)} |")
    return out + [""]


def knife_edges(rows: list[dict]) -> str:
    edge = [r["id"] for r in rows if r.get("knife_edge")]
    return f"{len(edge)}" + (f" ({', '.join(edge)})" if edge else "")


def against_problem(folder: Path | None) -> str | None:
    """Why ``--against`` cannot be read (None: it can, or is not asked for)."""
    if folder is not None and not (folder / "claims.csv").is_file():
        return f"--against {folder} holds no claims.csv of another run"
    return None


def digest(store) -> dict:
    """sha256 per cell of its runs' rows in run order, times left out: two runs of the plan give
    equal digests exactly when their results are bit-identical (the journal itself is too large
    to commit)."""

    def text(run):  # a (Key, run) as the plain tuples it was: a Key's repr names its fields
        cell, k = run
        return repr((tuple(cell), k))

    cells: dict = {}
    for (cell, k), row in sorted(store.results.items(), key=lambda kv: text(kv[0])):
        cells.setdefault(repr(tuple(cell)), []).append((k, {n: v for n, v in row.items() if n != "time_s"}))
    return {c: {"runs": len(rows), "sha256": rows_sha256(rows)} for c, rows in cells.items()}


def rows_sha256(rows: list[tuple[int, dict]]) -> str:
    """The digest of one cell's (run, row) pairs, rows without their times."""
    import hashlib

    return hashlib.sha256(json.dumps(sorted(rows, key=lambda kr: kr[0]), sort_keys=True).encode()).hexdigest()


def uniform(rows: list[dict]) -> list[dict]:
    """Rows with every key any of them has (empty where one has none)."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return [{k: r.get(k, "") for k in keys} for r in rows]


PAPERS_RUNS = "the paper" + chr(8217) + "s (100, 100, 50)"
TREND_VERDICTS = ("replicated", "reversed", "no effect", "inconclusive")


def against_exploratory(plan: Plan, physics: str, rows: list[dict]) -> list[str]:
    """Each claim's verdict here beside the exploratory runs that set the plan's counts (the plan's
    ``exploratory_runs``: seed 0, the paper's counts) and beside the previous plan's confirmatory
    run on the same physics (the plan's ``previous_run``), each named as it was made."""

    def read(path):
        return {r["id"]: r["verdict"] for r in csv.DictReader(open(path))} if path.is_file() else {}

    base = Path(__file__).parents[1]  # analysis/
    power = read(base / plan.doc["exploratory_runs"] / "claims.csv") if "exploratory_runs" in plan.doc else {}
    previous = plan.doc.get("previous_run", {}).get(physics)
    before = read(base / previous / "claims.csv") if previous else {}
    if not power and not before:
        return []
    head = ["| id |"]
    if power:
        head.append(f" exploratory runs (`{plan.doc['exploratory_runs']}`) |")
    if before:
        head.append(f" previous plan's run (`{previous}`) |")
    head.append(" this run |")
    lines = [
        "## Against the exploratory runs and the previous plan\n",
        "The exploratory runs set this plan's run counts (seed "
        f"{plan.test['exploratory_seed']}, the paper's counts, the previous plan's rule: "
        f"{plan.doc.get('exploratory_rule', 'see the plan')}); the previous plan's confirmatory run had its own "
        "seeds, counts and rule. Neither decides anything here: a verdict that differs can differ by seed, by "
        "count or by rule.\n",
        "".join(head),
        "|---|" + "---|" * (len(head) - 1),
    ]
    for r in rows:
        cells = (
            [r["id"]] + ([power.get(r["id"], "–")] if power else []) + ([before.get(r["id"], "–")] if before else [])
        )
        lines.append("| " + " | ".join(cells + [r["verdict"]]) + " |")
    return lines + [""]


def agreement(rows: list[dict], other: Path) -> str:
    """Where this run's verdicts and another run's (``other``/claims.csv, trends.csv) agree."""
    theirs = {}
    for name in ("claims.csv", "trends.csv"):
        path = other / name
        if path.exists():
            theirs.update({r["id"]: r for r in csv.DictReader(open(path))})
    lines = [f"## Verdicts here against `{other}`\n", "| id | claim | here | there | agree? |", "|---|---|---|---|---|"]
    same = 0
    for r in rows:
        t = theirs.get(r["id"])
        if t is None:
            continue
        agree = t["verdict"] == r["verdict"]
        same += agree
        lines.append(f"| {r['id']} | {r['claim']} | {r['verdict']} | {t['verdict']} | {'yes' if agree else '**no**'} |")
    lines.insert(
        1,
        f"{same} of {len(lines) - 3} verdicts agree. Where the two runs differ in their run counts as "
        "well as their physics, a verdict can differ by power alone: compare the intervals.\n",
    )
    return "\n".join(lines) + "\n"


SD_WORDS = {"delta": "the delta method's sd (closed form)", "bootstrap": "bootstrap sd"}


def how_to_read(plan: Plan) -> str:
    """The report's reading of its tables, every number from the plan."""
    test, rule = plan.test, plan.rule
    K = plan.looks
    looks = (
        f"A claim is looked at after each of {K} equal shares of its runs, with O'Brien-Fleming's z for that "
        "look (repeated intervals, the family's error rate kept), and stops drawing runs once decided"
        + (" (a knife-edge verdict does not stop it)" if plan.knife_edge else "")
        + ". "
        if K > 1
        else ""
    )
    edge = (
        f"Distance: how far the verdict lies from its nearest boundary (the smallest move of one interval "
        f"limit, in units of that limit's sd, that changes the verdict). ‡ knife-edge: a decided verdict nearer "
        f"than {fmt(plan.knife_edge)} · z / sqrt(2 (n - 1)) sd, the sd's own sampling error at its fewest runs "
        "n: another estimate of the sd could put it across; it is reported, never silently decided. "
        if plan.knife_edge
        else ""
    )
    return (
        "How to read: e is the share of the baseline's gap to the metric's best value that the backward-Q "
        "method closes (`[rule]` of the plan; 1 = all of it, < 0 = worse, never above 1); the paper's e comes "
        "from its own means, with its standard error from its Std. and run counts (the delta method). Our "
        f"interval is e ± z · {SD_WORDS[plan.sd]} at 1 - {fmt(test['alpha'])}/m; the difference's, (ours - "
        "paper's) ± z · sqrt(sd² + se²). Replicated: ours excludes 0 and the difference holds it; larger, "
        f"smaller: the difference excludes 0; no effect: ours inside ±{fmt(rule['margin'])}. {looks}Power: of "
        "these runs to detect the paper's e at the final level (their own spread); MDE: the least e they "
        f"detect with power {fmt(test['power'])}. {edge}Rule: `analysis/stats/confirmatory.py`.\n"
    )


def parts_lines(made: dict, store) -> list[str]:
    """The campaign's parts as they happened (``session.json``): each part's start and end, the commit
    its code was at, how it ended, the runs it made and those it resumed; and the runs of the journal
    that no part on record made (an earlier part whose record was lost)."""
    parts = made["parts"]
    lines = [
        f"Runs: {made['runs']} in the journal, made {parts[0]['start']} to {parts[-1]['end']} over "
        f"{len(parts)} part(s) on record, {made['wall_s']} s wall, on {platform.machine()}, {os.cpu_count()} "
        f"cores, Python {platform.python_version()}"
        + (
            f"; this report regenerated from the journal {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
            if store.resumed
            else ""
        )
        + ":\n",
        "| part | start | end | commit | ended | runs made | runs resumed | workers | load at its end |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, p in enumerate(parts, 1):
        lines.append(
            f"| {i} | {p['start']} | {p.get('end', '')} | `{p.get('commit') or 'not recorded'}` | {p['ended']} | "
            f"{p.get('runs_made', '')} | {p.get('resumed', 'not recorded')} | {p.get('workers', '')} | "
            f"{p.get('load', '')} |"
        )
    lost = made["runs"] - sum(p.get("runs_made", 0) for p in parts)
    if lost > 0:
        lines.append(
            f"\n{lost} of the journal's runs were made by an earlier part that is not on record (a part cut "
            "before the campaign kept each part from its start)."
        )
    return lines + [""]


def report(s: Session, store, claims, trends, argv, made, frozen, ledger) -> str:
    plan, ctx = s.plan, s.ctx
    undecided = [r for r in claims if r["family"] in ("table2", "table4", "table6") and r["verdict"] not in DECIDED]
    head = {
        "confirmatory": "**This is the confirmatory run** of the plan below: its claims, families, rule and run "
        "counts were committed before these runs were made, on seeds derived from the plan.",
        "exploratory": "**Exploratory**: the plan's claims on the exploratory seed at the paper's run counts, to "
        "set the plan's run counts by power. Not evidence for the claims.",
        "quick": "**Smoke test (`--quick`)**: a few runs per cell, small budgets. Not evidence.",
    }[s.mode]
    if s.mode == "confirmatory" and s.paper_runs:
        head = (
            f"**The confirmatory plan re-run on `{ctx.physics}` at the paper's run counts** (not the plan's): "
            "the same claims, families, rule and seeds; its power is that of the paper's counts."
        )
    trend_counts = {v: sum(t["verdict"] == v for t in trends) for v in TREND_VERDICTS}
    lines = [
        f"# {'Confirmatory reproduction' if s.mode == 'confirmatory' else s.mode.capitalize() + ' run'} of "
        "Wang, Li & Lin (2013)\n",
        head + "\n",
        f"Plan: `{plan.path.name}`, sha256 `{plan.sha256}`, "
        + (f"frozen in commit `{frozen}`." if frozen else "**not committed as it is** (not frozen).")
        + "  ",
        f"Seed {ctx.seed} ({'the first 63 bits of the plan sha256' if s.mode != 'exploratory' else 'exploratory'}); "
        f"run k of every cell uses SeedSequence(seed, spawn_key=(k,)); preset `{ctx.preset}`; physics "
        f"`{ctx.physics}` (the cliff walk has no physics: equations); runs per claim: "
        f"{PAPERS_RUNS if s.paper_runs or s.mode == 'exploratory' else 'the plan' + chr(8217) + 's'}.  ",
        f"Command: `python -m analysis.confirm {' '.join(argv)}`  ",
        *parts_lines(made, store),
        "## Verdicts\n",
        f"Held-out claims (Tables 2, 4, 6, Eq. (3) reading): {counts(claims, ('table2', 'table4', 'table6'))}.  ",
        f"BQSA read as Eq. (9) (secondary): {counts(claims, ('bqsa-eq9',))}.  ",
        f"Figs. 5 and 13 (trends): {trend_counts}.  ",
        f"Held-out claims left undecided (inconclusive or not testable): {len(undecided)}.  ",
        f"Decided but knife-edge (‡, within the sd's own error of a boundary): {knife_edges(claims + trends)}.\n",
        how_to_read(plan),
    ]
    lines += table_lines(claims, {f: t for f, t in plan.families.items() if f != "bqsa-eq9"}, plan)
    lines += [
        "## BQSA's forward update: Eq. (3) beside Eq. (9)\n",
        f"Algorithm 6 chooses a_(t+1) first, as Sarsa does, but writes its forward update as Eq. (9). The plan's "
        f"primary reading is `{plan.doc['primary_bqsa']}`; the other is the secondary family `bqsa-eq9`.\n",
        *bqsa_lines(claims),
        *table_lines(claims, {"bqsa-eq9": plan.families["bqsa-eq9"]}, plan),
    ]
    lines += [
        "## Figs. 5 and 13: do the trends hold?\n",
        "tau: over every pair of runs at two levels of the axis (the other axis held), the share where the "
        "metric is better at the level the paper favours, minus the share where it is worse (ties 0); "
        f"the interval is tau ± z · {SD_WORDS[plan.sd]} at 1 - {fmt(plan.test['alpha'])}/m (m = "
        f"{plan.family_size('figures')}). The paper gives no size for these trends, so replicated means the "
        "direction.\n",
        *trend_lines(trends),
    ]
    lines += against_exploratory(plan, ctx.physics, claims)
    if ledger:
        lines += ["## Every plan ever run (`analysis/report/ledger.csv`)\n", *ledger_lines(ledger)]
    lines += ["## Tables 1-6 from these runs\n"]
    paper_ctx = ctx
    for t in s.tables():
        lines.append(t.report(paper_ctx, store)[0])
    return "\n".join(lines)
