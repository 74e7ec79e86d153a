"""The plan's run counts from the exploratory runs: what each claim and trend needs for the plan's
power and precision, capped by one common cap that fits the plan's budgets (``--exploratory``'s
``allocation.json``)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from analysis.store import PAPER_RUNS, Key, has_physics
from analysis.confirm.kinds import TREND, kind
from bqlmj.physics import engine

if TYPE_CHECKING:
    from analysis.confirm.session import Session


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
    test = plan.test
    by_id = {c.id: c for c in plan.claims}
    need: dict[str, tuple[int, int]] = {}  # id -> (the paper's runs, runs needed)
    cost: dict[Key, float] = {}  # cell -> seconds of one run on the equations
    uses: dict[Key, list[str]] = {}  # cell -> the claims and trends that ask for it
    for r in claims:
        c = by_id[r["id"]]
        need[r["id"]] = (PAPER_RUNS[c.task], math.ceil(test["safety"] * kind(c).needed(plan, c, r)))
        for cell in s.claim_cells(c, 0):
            cost[cell.key] = r["seconds_per_run"]
            uses.setdefault(cell.key, []).append(r["id"])
    by_trend = {t.id: t for t in plan.trends}
    for r in trends:
        need[r["id"]] = (100, math.ceil(test["safety"] * TREND.needed(plan, r)))
        for row in TREND.cells(s, by_trend[r["id"]]):
            for cell in row:
                cost[cell.key] = r["seconds_per_run"]
                uses.setdefault(cell.key, []).append(r["id"])
    factor = test.get("mujoco_cost", {})

    def runs(cap):
        return {i: max(p, min(n, cap)) for i, (p, n) in need.items()}

    def seconds(cap, physics):
        got = runs(cap)
        total, mujoco = 0.0, engine(physics).mujoco
        for cell, ids in uses.items():
            task = cell.task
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
