"""The confirmatory reproduction under the frozen plan: ``python -m analysis.confirm``.

Runs every claim and trend of ``analysis/plan.toml`` at the plan's run counts, on the seed
its sha256 fixes, decides each with the plan's rule (``analysis/stats.py``: sized verdicts
on the baseline's gap, Bonferroni within each family) and writes ``REPRODUCTION.md``,
``claims.csv``, ``trends.csv`` and Tables 1-6 into ``--out``, and a row into the ledger
(``analysis/report/ledger.csv``). ``--exploratory`` runs the same claims on the
exploratory seed at the paper's run counts and writes ``power.csv``: each claim's power
there and the runs it needs for the plan's power, with the counts that fit the plan's
budget (how the plan's counts were set). ``--quick`` is a smoke test into scratch.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import norm

from analysis.common import (
    Campaign,
    PAPER_RUNS,
    QUICK_RUNS,
    Context,
    atomic,
    check_executor,
    check_stamp,
    check_out,
    dump_json,
    execution_arguments,
    flat_row,
    fmt,
    has_physics,
    open_store,
    write_csv,
)
from analysis.grid_figure import FIG5, FIG13
from analysis.plan import PLAN, Claim, Plan, Trend
from analysis.plan import load as load_plan
from analysis.stats.confirmatory import (
    DECIDED,
    SIZED_VERDICTS,
    decide_always,
    decide_shift,
    look_runs,
    mde,
    obf_bounds,
    paper_effect,
    paper_se,
    power,
    runs_for_power,
    trend_test,
    z_of,
)
from analysis.paper_table import T1, T2, T3, T4, T5, T6
from bqlmj import tasks
from bqlmj.physics import engine
from bqlmj.executor import RUN_FAULTS, Executor

TABLES = (T1, T2, T3, T4, T5, T6)
GRIDS = {5: FIG5, 13: FIG13}
LEDGER = Path(__file__).parent / "report" / "ledger.csv"
LEDGER_FIELDS = (
    "date",
    "plan_sha256",
    "frozen_in",
    "seed",
    "physics",
    "claims",
    *SIZED_VERDICTS,
    "trends",
    "trends_replicated",
    "trends_reversed",
    "trends_no_effect",
    "trends_inconclusive",
    "wall_s",
)


@dataclass
class Session:
    plan: Plan
    ctx: Context
    mode: str  # "confirmatory", "exploratory" or "quick"
    paper_runs: bool = False  # the paper's run counts in place of the plan's (a re-run on costlier physics)

    def runs(self, item: Claim | Trend) -> int:
        if self.mode == "quick":
            return QUICK_RUNS[item.task]
        if self.mode == "exploratory" or self.paper_runs:
            return PAPER_RUNS[item.task]
        return item.runs

    def looks(self) -> int:
        """Looks per claim (the plan's; one for the exploratory runs, which decide nothing)."""
        return 1 if self.mode == "exploratory" else self.plan.looks

    def here(self, task: str) -> bool:
        """Whether the task has this session's physics: a MuJoCo session leaves out the cliff walk
        (no physics), whose claims the equations' session decides once for both."""
        return self.ctx.physics in tasks.get(task).physics.choices

    def claims(self) -> list[Claim]:
        return [c for c in self.plan.claims if self.here(c.task)]

    def trends(self) -> list[Trend]:
        return [t for t in self.plan.trends if self.here(t.task)]

    def tables(self):
        return [t for t in TABLES if self.here(t.task)]

    def claim_cells(self, c: Claim, n: int | None = None) -> tuple[tuple, tuple]:
        n = self.runs(c) if n is None else n
        return (self.ctx.cell(c.task, c.a, runs=n, **c.a_over), self.ctx.cell(c.task, c.b, runs=n, **c.b_over))

    def trend_cells(self, t: Trend) -> list[list[tuple]]:
        """cells[s][k]: level k of the axis under test, in stratum s (a level of the other axis)."""
        g = GRIDS[t.figure]
        axes = {"alpha_b": g.alpha_b, "gamma_b": g.gamma_b}
        other = "gamma_b" if t.axis == "alpha_b" else "alpha_b"
        n = self.runs(t)
        return [
            [self.ctx.cell(t.task, g.method, runs=n, **{t.axis: v, other: o}) for v in axes[t.axis]]
            for o in axes[other]
        ]

    def cells(self, look: int | None = None, pending=None) -> list[tuple]:
        """The cells of look ``look`` (1-based; None: the last) for the claims ``pending`` (default
        all): their runs at that look's share; at the last look, the trends' and tables' too."""
        K = self.looks()
        look = K if look is None else look
        pending = self.claims() if pending is None else pending
        out = [x for c in pending if c.kind == "shift" or look == K for x in self.claim_cells(c, self.look_n(c, look))]
        if look == K:
            out += [x for t in self.trends() for row in self.trend_cells(t) for x in row]
            out += [c for t in self.tables() for c in t.cells(self.ctx)]
        return out

    def look_n(self, c: Claim, look: int) -> int:
        return look_runs(self.runs(c), self.looks())[look - 1]


def decide_claim(s: Session, store, c: Claim, look: int, boot_seed: int = 0) -> dict:
    """Claim ``c`` decided on its runs at look ``look`` (of ``s.looks()``), with that look's
    critical value: O'Brien-Fleming's for the family's alpha / m. ``boot_seed``: the bootstrap's
    seed, where the plan's sd is a bootstrap (v1-v3; v4's closed form reads none)."""
    plan, rule, test = s.plan, s.plan.rule, s.plan.test
    n = s.look_n(c, look)
    ca, cb = s.claim_cells(c, n)
    a, b = store.metric(ca, c.metric), store.metric(cb, c.metric)
    best = plan.best[c.metric]
    e_p = paper_effect(c.paper_a, c.paper_b, best)
    m = plan.family_size(c.family)
    row = {
        "id": c.id,
        "family": c.family,
        "claim": c.text(),
        "b": c.b,
        "m": m,
        "paper_a": c.paper_a,
        "paper_b": c.paper_b,
        "paper_e": e_p,
        "look": look,
        "looks": s.looks(),
    }
    secs = float(np.mean([x.get("time_s", 0.0) for x in store.rows(ca) + store.rows(cb)]))
    if c.kind == "always":
        hit_a, hit_b = int(np.sum(a == best)), float(np.mean(b == best))
        r = decide_always(hit_a, a.size, PAPER_RUNS[c.task], PAPER_RUNS[c.task], test["alpha"], m)
        row.update(r, mean_diff=float(a.mean() - b.mean()), control_share=hit_b, seconds_per_run=secs)
        return row
    fin_a, fin_b = a[np.isfinite(a)], b[np.isfinite(b)]
    sd_a = float(np.std(fin_a, ddof=1)) if fin_a.size > 1 else math.nan
    sd_b = float(np.std(fin_b, ddof=1)) if fin_b.size > 1 else math.nan
    # The paper's e carries its own error: from its Std. where it prints one, else (the plan's
    # declared proxy, test.paper_sd = "ours") from our runs' spread of that arm.
    p_sd_a = c.paper_sd_a if math.isfinite(c.paper_sd_a) else sd_a
    p_sd_b = c.paper_sd_b if math.isfinite(c.paper_sd_b) else sd_b
    se_p = paper_se(c.paper_a, c.paper_b, best, p_sd_a, p_sd_b, PAPER_RUNS[c.task])
    z = obf_bounds(test["alpha"] / m, s.looks())[look - 1]
    r = decide_shift(
        a,
        b,
        best,
        e_p,
        test["alpha"],
        m,
        rule["margin"],
        tuple(plan.doc["bounds"].get(c.metric, ())),
        rule["at_bound"],
        test["n_boot"],
        paper_sd=se_p if math.isfinite(se_p) else 0.0,
        z=z,
        seed=boot_seed,
        sd_method=plan.sd,
        knife_edge=plan.knife_edge,
    )
    if not c.testable:
        r = {**r, "verdict": "not testable here", "reason": c.reason}
    gap = float(np.mean(fin_b) - best) if fin_b.size else math.nan
    n_min = min(r["n"])
    row.update(
        r,
        paper_sd_source="the paper's Std." if math.isfinite(c.paper_sd_a) else "our runs' sd (proxy)",
        sd_a=sd_a,
        sd_b=sd_b,
        gap_b=gap,
        power=power(e_p, sd_a, sd_b, gap, n_min, test["alpha"], m) if math.isfinite(gap) else math.nan,
        mde=mde(sd_a, sd_b, gap, n_min, test["alpha"], m, test["power"]) if math.isfinite(gap) else math.nan,
        runs_needed=runs_for_power(e_p, sd_a, sd_b, gap, test["alpha"], m, test["power"])
        if math.isfinite(gap) and np.isfinite(e_p)
        else math.inf,
        seconds_per_run=secs,
    )
    return row


def decide_claims(s: Session, store, label: str = "runs") -> list[dict]:
    """Every claim of the session, looked at after each equal share of its runs: a claim decided at
    a look (a verdict in DECIDED, not flagged knife-edge) keeps that verdict and draws no more runs;
    the last look decides the rest. Runs the cells each look needs first."""
    final: dict[str, dict] = {}
    K = s.looks()
    for look in range(1, K + 1):
        pending = [c for c in s.claims() if c.id not in final]
        store.ensure(s.cells(look, pending), label=f"{label}, look {look} of {K}" if K > 1 else label)
        for c in pending:
            if c.kind == "always" and look < K:
                continue
            row = decide_claim(s, store, c, look)
            if look == K or (row["verdict"] in DECIDED and not row.get("knife_edge")):
                final[c.id] = row
    return [final[c.id] for c in s.claims()]


def decide_trends(s: Session, store) -> list[dict]:
    plan = s.plan
    out = []
    for t in s.trends():
        sign = 1.0 if (t.better == "smaller") == (t.direction == "lower") else -1.0  # metric rises with the axis
        groups = [[sign * store.metric(cell, t.metric) for cell in row] for row in s.trend_cells(t)]
        m = plan.family_size(t.family)
        r = trend_test(
            groups,
            plan.test["alpha"],
            m,
            plan.rule["trend_margin"],
            n_boot=plan.test["n_boot"] // 2,
            sd_method=plan.sd,
            knife_edge=plan.knife_edge,
        )
        n0 = min(len(g) for row in groups for g in row)
        k = (r["z"] + float(norm.ppf(plan.test["power"]))) * r["sd"] / r["tau"] if r["tau"] > 0 else math.inf
        need = math.ceil(n0 * k**2) if math.isfinite(k) else math.inf
        secs = [x.get("time_s", 0.0) for row in s.trend_cells(t) for cell in row for x in store.rows(cell)]
        out.append(
            {
                "id": t.id,
                "family": t.family,
                "claim": t.text(),
                "m": m,
                "n": n0,
                **r,
                "runs_needed": need,
                "seconds_per_run": float(np.mean(secs)),
                "cells": len(groups) * len(groups[0]),
            }
        )
    return out


def allocate(s: Session, claims: list[dict], trends: list[dict], workers: int) -> dict:
    """Runs per claim and trend, from the exploratory runs: ``safety`` times the larger of the
    runs each needs for the plan's power against the paper's e at its family's level (against
    the margin where the paper's own means do not point the claimed way) and the runs that
    narrow its interval to the plan's ``precision`` at the last look's z; at least the paper's,
    capped by one common cap, the largest whose runs fit both budgets: 60% of ``budget_minutes``
    on ``workers`` for the equations, and ``mujoco_budget_cpu_hours`` for mujoco-native (its
    runs cost ``mujoco_cost`` times the equations', per task; the cliff walk runs once). Cells
    that several claims share are counted once, at the most runs any of them asks."""
    plan = s.plan
    test, margin = plan.test, plan.rule["margin"]
    by_id = {c.id: c for c in plan.claims}
    need: dict[str, tuple[int, int]] = {}  # id -> (the paper's runs, runs needed)
    cost: dict[tuple, float] = {}  # cell -> seconds of one run on the equations
    uses: dict[tuple, list[str]] = {}  # cell -> the claims and trends that ask for it
    for r in claims:
        c = by_id[r["id"]]
        paper, n = PAPER_RUNS[c.task], PAPER_RUNS[c.task]
        if c.testable and c.kind == "shift" and r["verdict"] != "not testable here":
            n = r["runs_needed"]
            if not r["paper_e"] > 0:
                n = runs_for_power(margin, r["sd_a"], r["sd_b"], r["gap_b"], test["alpha"], r["m"], test["power"])
            last = obf_bounds(test["alpha"] / r["m"], plan.looks)[-1]
            n = max(n, _for_precision(last * r["sd"], min(r["n"]), test))
        need[r["id"]] = (paper, math.ceil(test["safety"] * n))
        for cell in s.claim_cells(c, 0):
            cost[cell[:4]] = r["seconds_per_run"]
            uses.setdefault(cell[:4], []).append(r["id"])
    by_trend = {t.id: t for t in plan.trends}
    for r in trends:
        n = max(r["runs_needed"], _for_precision(r["z"] * r["sd"], r["n"], test))
        need[r["id"]] = (100, math.ceil(test["safety"] * n))
        for row in s.trend_cells(by_trend[r["id"]]):
            for cell in row:
                cost[cell[:4]] = r["seconds_per_run"]
                uses.setdefault(cell[:4], []).append(r["id"])
    factor = test.get("mujoco_cost", {})

    def runs(cap):
        return {i: max(p, min(n, cap)) for i, (p, n) in need.items()}

    def seconds(cap, physics):
        got = runs(cap)
        total, mujoco = 0.0, engine(physics).mujoco
        for cell, ids in uses.items():
            task = cell[0]
            if mujoco and not has_physics(task):  # the cliff walk runs on the equations only
                continue
            total += max(got[i] for i in ids) * cost[cell] * (factor.get(task, 1.0) if mujoco else 1.0)
        return total

    budget_eq = test["budget_minutes"] * 60 * 0.6 * workers
    budget_mj = test.get("mujoco_budget_cpu_hours", math.inf) * 3600

    def fits(cap):
        return seconds(cap, "equations") <= budget_eq and seconds(cap, "mujoco-native") <= budget_mj

    lo, hi = 100, 10**6
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return {
        "cap": lo,
        "cpu_seconds": {"equations": seconds(lo, "equations"), "mujoco-native": seconds(lo, "mujoco-native")},
        "budget_cpu_seconds": {"equations": budget_eq, "mujoco-native": budget_mj},
        "needed": {i: n for i, (_, n) in need.items()},
        "runs": {i: int(v) for i, v in runs(lo).items()},
    }


def _for_precision(half_width: float, n: int, test: dict) -> float:
    """The runs per arm that narrow an interval of ``half_width`` at ``n`` runs to the plan's
    ``precision`` (half-widths shrink as 1/sqrt(n)); 0 when the plan sets none."""
    target = test.get("precision")
    if not target or not np.isfinite(half_width):
        return 0.0
    return math.ceil(n * (half_width / target) ** 2)


def _interval(ci) -> str:
    lo, hi = ci
    return f"[{fmt(lo, 3)}, {fmt(hi, 3)}]"


def table_lines(rows: list[dict], families: dict, plan: Plan) -> list[str]:
    alpha = plan.test["alpha"]
    out = []
    for fam, title in families.items():
        mine = [r for r in rows if r["family"] == fam and "tau" not in r]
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
            paper = f"{fmt(r['paper_a'])} / {fmt(r['paper_b'])}, {fmt(r['paper_e'], 3)}"
            if "control_share" in r:  # "always": a share with its exact interval, Fisher's test against the paper's
                paper = f"{fmt(r['paper_a'])} / {fmt(r['paper_b'])}, every run of {r['n'][1]}"
                eff = f"share at best {fmt(r['effect'], 3)} {_interval(r['ci'])} (Clopper-Pearson)"
                diff = f"Fisher p {fmt(r['p'], 3)}"
                verdict += f"; {r['b']} reaches it in {fmt(r['control_share'])} of its runs"
            else:
                paper += f" ± {fmt(r.get('paper_sd'), 2)}" + (
                    "" if r.get("paper_sd_source", "").startswith("the") else "*"
                )
                eff = f"{fmt(r['effect'], 3)} {_interval(r['ci'])}"
                diff = _interval(r.get("diff_ci", (math.nan, math.nan)))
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
    for r in rows:
        lo, hi = r["ci"]
        out.append(
            f"| {r['id']} | {r['claim']} | {fmt(r['tau'], 3)} [{fmt(lo, 3)}, {fmt(hi, 3)}] | {r['n']} | "
            f"{fmt(r.get('distance'), 2)} | **{r['verdict']}**{' ‡ knife-edge' if r.get('knife_edge') else ''} |"
        )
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
        cell = lambda x: f"{fmt(x['effect'], 3)} [{fmt(x['ci'][0], 3)}, {fmt(x['ci'][1], 3)}], **{x['verdict']}**"  # noqa: E731
        out.append(f"| {primary['claim']} | {cell(primary)} | {cell(r)} |")
    return out + [""]


def knife_edges(rows: list[dict]) -> str:
    edge = [r["id"] for r in rows if r.get("knife_edge")]
    return f"{len(edge)}" + (f" ({', '.join(edge)})" if edge else "")


def counts(rows: list[dict], families=None) -> dict:
    keep = [r for r in rows if families is None or r["family"] in families]
    return {v: sum(r["verdict"] == v for r in keep) for v in SIZED_VERDICTS}


def ledger_problem(path: Path) -> str | None:
    """Why ``path`` cannot take a ledger row (None: it can): a file that exists must be a ledger,
    its first line the ledger's header, so that no row is appended to a file that is not one."""
    if not path.exists():
        return None
    if not path.is_file():
        return f"--ledger {path} is not a file"
    with open(path, errors="replace") as fh:
        head = fh.readline().rstrip("\n")
    if head and head != ",".join(LEDGER_FIELDS):
        return f"--ledger {path} is not a ledger (its first line is not the ledger's header): nothing appended"
    return None


def against_problem(folder: Path | None) -> str | None:
    """Why ``--against`` cannot be read (None: it can, or is not asked for)."""
    if folder is not None and not (folder / "claims.csv").is_file():
        return f"--against {folder} holds no claims.csv of another run"
    return None


def read_ledger(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return list(csv.DictReader(io.StringIO(path.read_text())))


def append_ledger(path: Path, row: dict) -> None:
    """One row per confirmatory run; the header is written with the first. A single O_APPEND
    write: two runs at once cannot interleave their rows."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, LEDGER_FIELDS, lineterminator="\n")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        if os.fstat(fd).st_size == 0:
            w.writeheader()
        w.writerow({k: row.get(k, "") for k in LEDGER_FIELDS})
        os.write(fd, buf.getvalue().encode())
    finally:
        os.close(fd)


def ledger_lines(rows: list[dict]) -> list[str]:
    out = [
        "| date | plan sha256 | frozen in | physics | claims | replicated | larger | smaller | no effect | reversed "
        "| inconclusive | not testable | trends (replicated) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['date']} | `{r['plan_sha256'][:16]}` | `{(r['frozen_in'] or 'not frozen')[:10]}` | "
            f"{r['physics']} | {r['claims']} | {r['replicated']} | {r['larger']} | {r['smaller']} | "
            f"{r['no effect']} | {r['reversed']} | {r['inconclusive']} | {r['not testable here']} | "
            f"{r['trends']} ({r['trends_replicated']}) |"
        )
    return out + [""]


def main(argv=None) -> int:
    """The command line (see ``--help``): 0 done, 2 for a bad input, 1 if a file cannot be
    written (a full disk), 130 when interrupted (the journal keeps every finished run)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        return _main(argv)
    except OSError as e:  # a full disk, a folder made read-only under the run: one line, as train says it
        where = f"{e.filename}: " if e.filename else ""
        print(
            f"analysis.confirm: error: {where}{e.strerror or e} (the journal keeps every finished run)", file=sys.stderr
        )
        return 1


def _main(argv) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.confirm", description=__doc__.split("\n\n")[0])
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
    if mode == "confirmatory" and not frozen and not args.allow_unfrozen:
        print(
            f"{prog}: error: {args.plan} is not committed as it is: freeze the plan in a commit first "
            "(or --allow-unfrozen)",
            file=sys.stderr,
        )
        return 2
    stamp = args.out / "plan.sha256"
    # What the runs depend on: the plan's hash fixes the seed, except for the exploratory runs (its seed).
    made_by = plan.sha256 if mode != "exploratory" else f"exploratory-seed-{plan.test['exploratory_seed']}"
    if not check_stamp(args, made_by, prog):
        return 2
    ledger = args.ledger or (args.out / "ledger.csv" if mode == "quick" else LEDGER)
    problem = ledger_problem(ledger) or against_problem(args.against)
    if problem:
        print(f"{prog}: error: {problem}", file=sys.stderr)
        return 2
    if not (check_executor(args, prog) and check_out(args, prog)):
        return 2
    atomic(stamp, made_by + "\n")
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
    try:
        store = open_store(ctx, args)
    except ValueError as e:
        print(f"{prog}: error: --resume: {e}", file=sys.stderr)
        return 2
    store.curves, store.compact = False, True  # the claims read no curve; the compact journal is committed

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
    write_csv(args.out / "claims.csv", _uniform([flat_row(r) for r in claims]))
    write_csv(args.out / "trends.csv", _uniform([flat_row(r) for r in trends]))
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
        **{
            f"trends_{v.replace(' ', '_')}": sum(t["verdict"] == v for t in trends)
            for v in ("replicated", "reversed", "no effect", "inconclusive")
        },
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


def digest(store) -> dict:
    """sha256 per cell of its runs' rows in run order, times left out: two runs of the plan give
    equal digests exactly when their results are bit-identical (the journal itself is too large
    to commit)."""
    cells: dict = {}
    for (cell, k), row in sorted(store.results.items(), key=lambda kv: repr(kv[0])):
        cells.setdefault(repr(cell), []).append((k, {n: v for n, v in row.items() if n != "time_s"}))
    return {c: {"runs": len(rows), "sha256": rows_sha256(rows)} for c, rows in cells.items()}


def rows_sha256(rows: list[tuple[int, dict]]) -> str:
    """The digest of one cell's (run, row) pairs, rows without their times."""
    import hashlib

    return hashlib.sha256(json.dumps(sorted(rows, key=lambda kr: kr[0]), sort_keys=True).encode()).hexdigest()


def _uniform(rows: list[dict]) -> list[dict]:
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

    base = Path(__file__).parent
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
        if "tau" in r:
            continue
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


if __name__ == "__main__":
    sys.exit(main())
