"""The design: the cost pilot and the allocator that set the runs per cell within the plan's budget."""

from __future__ import annotations

import math

import numpy as np

from analysis.robustness.cells import arms
from analysis.robustness.plan import Study
from analysis.robustness.plan import base_runs
from analysis.stats.confirmatory import change_mde, change_power, change_se, gap_effect, runs_for_change
from analysis.store import Cell, Context, Key, Store, key


def allocate(cells: list[dict], budget: float) -> dict:
    """Runs per arm on each variant for every cell within ``budget`` CPU-seconds.

    A cell (a dict) names its ``variant``, its two ``arms`` and their ``cost`` (seconds per run),
    ``need`` (the runs per arm for the target power; inf when no count up to ``n_max`` reaches it),
    ``n_max`` (the base's runs: a variant run pairs with the base run of its index), and the design's
    sd inputs (``sd_a``, ``sd_b``, ``gap_b``, ``e_base``, ``n_base``, ``z``, ``power``). Arms that
    several cells share (a task's claims on two metrics) are run once, at the most runs any asks.

    First the cells whose need fits, cheapest first, each at its need; then the rest share what is
    left at one common cap (the largest that fits). Every cell gets at least 3 runs per arm, and
    reads all the runs its arms get for other cells. A cell
    below its need is cut; every cell states its design power
    and MDE at the runs it gets, and its ``limit``: "budget" (fewer runs than it needs), "base" (no
    count up to ``n_max`` reaches the power: the base's own runs leave too wide an interval), or ""."""
    got: dict[tuple, int] = {}

    def extra(cell: dict, n: int, have: dict) -> float:
        return sum(max(0, n - have.get((cell["variant"], a), 0)) * s for a, s in zip(cell["arms"], cell["cost"]))

    def give(cell: dict, n: int, have: dict) -> None:
        for a in cell["arms"]:
            have[(cell["variant"], a)] = max(n, have.get((cell["variant"], a), 0))

    spent, runs, pending = 0.0, {}, [c for c in cells if math.isfinite(c["need"])]
    while pending:
        cell = min(pending, key=lambda c: extra(c, min(c["need"], c["n_max"]), got))
        n = int(min(cell["need"], cell["n_max"]))
        cost = extra(cell, n, got)
        if spent + cost > budget:
            break
        spent += cost
        give(cell, n, got)
        runs[(cell["id"], cell["variant"])] = n
        pending.remove(cell)
    rest = [c for c in cells if (c["id"], c["variant"]) not in runs]

    def at_cap(cap: int) -> tuple[float, dict, dict]:
        have, out = dict(got), {}
        total = spent
        for c in rest:
            mine = min(have.get((c["variant"], a), 0) for a in c["arms"])
            n = int(min(c["n_max"], max(cap, mine, 3)))
            total += extra(c, n, have)
            give(c, n, have)
            out[(c["id"], c["variant"])] = n
        return total, out, have

    lo, hi = 3, max([c["n_max"] for c in rest], default=3)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if at_cap(mid)[0] <= budget else (lo, mid - 1)
    total, capped, have = at_cap(lo)
    runs.update(capped)
    out = []
    for c in cells:  # a cell reads every run its arms get for another cell: they cost nothing more
        n = int(min(c["n_max"], max(runs[(c["id"], c["variant"])], min(have[(c["variant"], a)] for a in c["arms"]))))
        se = change_se(c["sd_a"], c["sd_b"], c["gap_b"], c["e_base"], n, c["n_base"])
        out.append(
            {
                "id": c["id"],
                "variant": c["variant"],
                "runs": n,
                "need": c["need"],
                "limit": "budget" if n < min(c["need"], c["n_max"]) else "base" if c["need"] > c["n_max"] else "",
                "power": change_power(c["e_base"], se, c["z"]),
                "mde": change_mde(se, c["z"], c["power"]),
            }
        )
    return {"cells": out, "cpu_seconds": total, "budget_cpu_seconds": budget, "fits": total <= budget}


def pilot_factors(study: Study, store: Store, ctx: Context) -> dict:
    """(task, variant) -> a variant run's cost over a base run's: summed times of the pilot's runs
    of the same arms and run indices."""
    n = study.test["pilot_runs"]
    out = {}
    for task, vs in study.variants.items():
        mine = [c for c in study.claims if c.task == task]

        def seconds(v):
            return sum(x["time_s"] for c in mine for cell in arms(ctx, c, v, n) for x in store.rows(cell))

        base = seconds("")
        out.update({(task, v): seconds(v) / base for v in vs})
    return out


def pilot_cells(study: Study, ctx: Context) -> list[Cell]:
    n = study.test["pilot_runs"]
    return [x for c in study.claims for v in ("", *study.variants[c.task]) for x in arms(ctx, c, v, n)]


def design(study: Study, base: Store, factors: dict, ctx: Context) -> dict:
    """The design from the base's drawn runs (spreads, e, seconds per run) and the pilot's cost
    factors: the base's missing runs up to plan v3's counts first, then ``allocate`` within the
    rest of the budget."""
    test = study.test
    budget = test["budget_wall_hours"] * 3600 * test["workers"]
    target: dict[Key, int] = {}  # base cell -> its runs
    spread, cells = {}, []
    for c in study.claims:
        a, b = arms(ctx, c, "", base_runs(study.base_plan, c))
        n = min(base.drawn(a), base.drawn(b))
        xa, xb = (np.array([base.results[key(cell, k)][c.metric] for k in range(n)], float) for cell in (a, b))
        best = study.base_plan.best[c.metric]
        secs = {cell.key: float(np.mean([base.results[key(cell, k)]["time_s"] for k in range(n)])) for cell in (a, b)}
        spread[c.id] = {
            "n_drawn": n,
            "sd_a": float(np.std(xa, ddof=1)),
            "sd_b": float(np.std(xb, ddof=1)),
            "gap_b": float(xb.mean() - best),
            "e_base": gap_effect(xa, xb, best),
            "seconds": secs,
        }
        for cell in (a, b):
            target[cell.key] = max(target.get(cell.key, 0), base_runs(study.base_plan, c))
    base_cost = 0.0
    for cell, want in target.items():
        have = base.drawn(cell)
        mean = next(s["seconds"][cell] for s in spread.values() if cell in s["seconds"])
        base_cost += max(0, want - have) * mean
    for c, v in study.cells():
        s, z = spread[c.id], study.z(c.task)
        a, b = (cell.key for cell in arms(ctx, c, "", 0))
        n0 = base_runs(study.base_plan, c)
        need = runs_for_change(s["e_base"], s["sd_a"], s["sd_b"], s["gap_b"], n0, z, test["power"])
        cells.append(
            {
                "id": c.id,
                "variant": v,
                "arms": (a, b),
                "cost": tuple(s["seconds"][x] * factors[(c.task, v)] for x in (a, b)),
                "need": math.ceil(need * test["safety"]) if math.isfinite(need) else math.inf,
                "n_max": n0,
                "n_base": n0,
                "z": z,
                "power": test["power"],
                **{k: s[k] for k in ("sd_a", "sd_b", "gap_b", "e_base")},
            }
        )
    alloc = allocate(cells, budget - base_cost)
    return {
        "budget_cpu_seconds": budget,
        "base_cpu_seconds": base_cost,
        "variant_cpu_seconds": alloc["cpu_seconds"],
        "fits": alloc["fits"],
        "factors": {f"{t} {v}": f for (t, v), f in factors.items()},
        "spread": {i: {k: x for k, x in s.items() if k != "seconds"} for i, s in spread.items()},
        "cells": alloc["cells"],
    }
