"""The kinds of what a plan claims, one class each: the runs it draws at a look, how it is decided
(its row of ``claims.csv`` or ``trends.csv``), the runs it needs for the plan's power, and its row
in the report's tables.

A new kind of claim is one class here, its entry in ``KINDS``, its name in ``analysis.plan.KINDS``
(what a plan may declare), and its tests. Trends (Figs. 5 and 13) are the plan's ``[[trend]]``
entries, one kind of their own (``TREND``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.stats import norm

from analysis.store import PAPER_RUNS
from analysis.common import fmt
from analysis.grid_figure import FIG5, FIG13
from analysis.plan import Claim, Plan, Trend
from analysis.stats.confirmatory import (
    DECIDED,
    SIZED_VERDICTS,
    decide_always,
    decide_shift,
    mde,
    obf_bounds,
    paper_effect,
    paper_se,
    power,
    runs_for_power,
    trend_test,
)

if TYPE_CHECKING:
    from analysis.confirm.session import Session


def _arms(s: Session, store, c: Claim, look: int) -> tuple[dict, np.ndarray, np.ndarray, float]:
    """A claim's two arms at look ``look`` (the metric of each run of a and of b), the head of its
    row, and the mean seconds of one of its runs."""
    n = s.look_n(c, look)
    ca, cb = s.claim_cells(c, n)
    a, b = store.metric(ca, c.metric), store.metric(cb, c.metric)
    row = {
        "id": c.id,
        "family": c.family,
        "claim": c.text(),
        "b": c.b,
        "m": s.plan.family_size(c.family),
        "paper_a": c.paper_a,
        "paper_b": c.paper_b,
        "paper_e": paper_effect(c.paper_a, c.paper_b, s.plan.best[c.metric]),
        "look": look,
        "looks": s.looks(),
    }
    secs = float(np.mean([x.get("time_s", 0.0) for x in store.rows(ca) + store.rows(cb)]))
    return row, a, b, secs


def interval(ci) -> str:
    """An interval as the report's tables print it: [lo, hi] to 3 significant digits."""
    lo, hi = ci
    return f"[{fmt(lo, 3)}, {fmt(hi, 3)}]"


def for_precision(half_width: float, n: int, test: dict) -> float:
    """The runs per arm that narrow an interval of ``half_width`` at ``n`` runs to the plan's
    ``precision`` (half-widths shrink as 1/sqrt(n)); 0 when the plan sets none."""
    target = test.get("precision")
    if not target or not np.isfinite(half_width):
        return 0.0
    return math.ceil(n * (half_width / target) ** 2)


class Shift:
    """a's metric lower (or higher) than b's, sized: e, the share of b's gap to the metric's best
    value that a closes, against the paper's e. Looked at after each equal share of its runs."""

    name = "shift"

    def draws(self, look: int, looks: int) -> bool:
        """Whether the claim's runs are drawn, and the claim decided, at look ``look`` of ``looks``."""
        return True

    def decide(self, s: Session, store, c: Claim, look: int, boot_seed: int = 0) -> dict:
        plan, rule, test = s.plan, s.plan.rule, s.plan.test
        row, a, b, secs = _arms(s, store, c, look)
        best, e_p, m = plan.best[c.metric], row["paper_e"], row["m"]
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

    def needed(self, plan: Plan, c: Claim, r: dict) -> float:
        """The runs per arm the claim needs (before the plan's safety factor), from its row ``r`` on
        the exploratory runs: for the plan's power against the paper's e at its family's level
        (against the margin where the paper's means do not point the claimed way), and for the
        plan's precision at the last look's z. The paper's runs where the claim is not testable."""
        test = plan.test
        if not c.testable or r["verdict"] == "not testable here":
            return PAPER_RUNS[c.task]
        n = r["runs_needed"]
        if not r["paper_e"] > 0:
            n = runs_for_power(
                plan.rule["margin"], r["sd_a"], r["sd_b"], r["gap_b"], test["alpha"], r["m"], test["power"]
            )
        last = obf_bounds(test["alpha"] / r["m"], plan.looks)[-1]
        return max(n, for_precision(last * r["sd"], min(r["n"]), test))

    def cells(self, r: dict, verdict: str) -> tuple[str, str, str, str]:
        """The row's paper, ours and difference columns in the report's table, and its verdict."""
        paper = f"{fmt(r['paper_a'])} / {fmt(r['paper_b'])}, {fmt(r['paper_e'], 3)}"
        paper += f" ± {fmt(r.get('paper_sd'), 2)}" + ("" if r.get("paper_sd_source", "").startswith("the") else "*")
        eff = f"{fmt(r['effect'], 3)} {interval(r['ci'])}"
        return paper, eff, interval(r.get("diff_ci", (math.nan, math.nan))), verdict


class Always(Shift):
    """a at the metric's best value in every run (the paper's "always reaches the goal"), unlike b:
    our share with its exact interval, Fisher's test against the paper's. Decided once, on all
    of its runs."""

    name = "always"

    def draws(self, look: int, looks: int) -> bool:
        return look == looks

    def decide(self, s: Session, store, c: Claim, look: int, boot_seed: int = 0) -> dict:
        row, a, b, secs = _arms(s, store, c, look)
        best = s.plan.best[c.metric]
        hit_a, hit_b = int(np.sum(a == best)), float(np.mean(b == best))
        r = decide_always(hit_a, a.size, PAPER_RUNS[c.task], PAPER_RUNS[c.task], s.plan.test["alpha"], row["m"])
        row.update(r, mean_diff=float(a.mean() - b.mean()), control_share=hit_b, seconds_per_run=secs)
        return row

    def needed(self, plan: Plan, c: Claim, r: dict) -> float:
        return PAPER_RUNS[c.task]  # a share of every run: the paper's count, no power to size

    def cells(self, r: dict, verdict: str) -> tuple[str, str, str, str]:
        paper = f"{fmt(r['paper_a'])} / {fmt(r['paper_b'])}, every run of {r['n'][1]}"
        eff = f"share at best {fmt(r['effect'], 3)} {interval(r['ci'])} (Clopper-Pearson)"
        verdict += f"; {r['b']} reaches it in {fmt(r['control_share'])} of its runs"
        return paper, eff, f"Fisher p {fmt(r['p'], 3)}", verdict


KINDS: dict[str, Shift] = {k.name: k for k in (Shift(), Always())}


def kind(c: Claim) -> Shift:
    """The claim's kind (the plan's checks admit only the names in ``KINDS``)."""
    return KINDS[c.kind]


GRIDS = {5: FIG5, 13: FIG13}  # a trend's grid of (alpha_b, gamma_b), by its figure


class TrendKind:
    """A trend of Figs. 5 and 13: the metric better where the axis takes the values the paper
    favours, the other axis held. tau over every pair of runs at two levels; decided once."""

    name = "trend"

    def cells(self, s: Session, t: Trend) -> list[list[tuple]]:
        """cells[s][k]: level k of the axis under test, in stratum s (a level of the other axis)."""
        g = GRIDS[t.figure]
        axes = {"alpha_b": g.alpha_b, "gamma_b": g.gamma_b}
        other = "gamma_b" if t.axis == "alpha_b" else "alpha_b"
        n = s.runs(t)
        return [
            [s.ctx.cell(t.task, g.method, runs=n, **{t.axis: v, other: o}) for v in axes[t.axis]] for o in axes[other]
        ]

    def decide(self, s: Session, store, t: Trend) -> dict:
        plan = s.plan
        sign = 1.0 if (t.better == "smaller") == (t.direction == "lower") else -1.0  # metric rises with the axis
        cells = self.cells(s, t)
        groups = [[sign * store.metric(cell, t.metric) for cell in row] for row in cells]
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
        secs = [x.get("time_s", 0.0) for row in cells for cell in row for x in store.rows(cell)]
        return {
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

    def needed(self, plan: Plan, r: dict) -> float:
        """The runs per grid cell for the plan's power and precision (before its safety factor)."""
        return max(r["runs_needed"], for_precision(r["z"] * r["sd"], r["n"], plan.test))

    def row(self, r: dict) -> str:
        return (
            f"| {r['id']} | {r['claim']} | {fmt(r['tau'], 3)} {interval(r['ci'])} | {r['n']} | "
            f"{fmt(r.get('distance'), 2)} | **{r['verdict']}**{' ‡ knife-edge' if r.get('knife_edge') else ''} |"
        )


TREND = TrendKind()


def decide_claim(s: Session, store, c: Claim, look: int, boot_seed: int = 0) -> dict:
    """Claim ``c`` decided on its runs at look ``look`` (of ``s.looks()``), with that look's
    critical value: O'Brien-Fleming's for the family's alpha / m. ``boot_seed``: the bootstrap's
    seed, where the plan's sd is a bootstrap (v1-v3; v4's closed form reads none)."""
    return kind(c).decide(s, store, c, look, boot_seed)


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
            if not kind(c).draws(look, K):
                continue
            row = decide_claim(s, store, c, look)
            if look == K or (row["verdict"] in DECIDED and not row.get("knife_edge")):
                final[c.id] = row
    return [final[c.id] for c in s.claims()]


def decide_trends(s: Session, store) -> list[dict]:
    return [TREND.decide(s, store, t) for t in s.trends()]


def counts(rows: list[dict], families=None) -> dict:
    keep = [r for r in rows if families is None or r["family"] in families]
    return {v: sum(r["verdict"] == v for r in keep) for v in SIZED_VERDICTS}
