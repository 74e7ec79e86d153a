"""The design: the thread-CPU cost pilot, each row's power for both outcomes, and the runs that fit the budget."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from analysis.stats.confirmatory import change_powers, delta_sd, gap_effect
from analysis.store import Cell, Key, Store
from analysis.survival.cells import arms
from analysis.survival.plan import Row, Survival
from bqlmj import tasks


def pilot(s: Survival, ctxs: dict) -> dict:
    """Every distinct arm's pilot runs (the plan's pilot_runs on its pilot_seed), in this process
    one at a time, each timed in thread CPU: cell -> [(cpu_s, steps or None)]."""
    from bqlmj.config import default_config
    from bqlmj.learner import make_task, run

    n, seed = s.test["pilot_runs"], s.test["pilot_seed"]
    cells = dict.fromkeys(x.key for r in s.rows for side in (False, True) for x in arms(ctxs, r, side, n))
    out = {}
    for cell in cells:
        task, method, physics, overrides = cell
        cfg = default_config(task, method, physics=physics, **dict(overrides))
        t = make_task(cfg)
        run(cfg.replace(episodes=1, max_steps=2), 0, seed, t)  # compiled, loaded: not timed
        got = []
        for k in range(n):
            t0 = time.thread_time()
            r = run(cfg, k, seed, t)
            got.append((time.thread_time() - t0, r.get("steps")))
        out[cell] = got
        print(
            f"pilot {task} {method} {physics} {dict(overrides).get('variant', '')}: "
            f"{np.mean([g[0] for g in got]):.3f} CPU-s per run",
            file=sys.stderr,
        )
    return out


def cost_per_run(cell: Key, base_cell: Key, pilots: dict, journal_steps: float | None) -> float:
    """A run's thread-CPU seconds: the pilot's CPU per step times the steps a run of ``cell`` takes,
    the base's mean over its journal times the paired pilot runs' ratio (cell over base); where a
    task's runs count no steps, the pilot's CPU per run."""
    mine, base = pilots[cell], pilots[base_cell]
    if journal_steps is None or any(g[1] is None for g in mine + base):
        return float(np.mean([g[0] for g in mine]))
    per_step = sum(g[0] for g in mine) / sum(g[1] for g in mine)
    ratio = sum(g[1] for g in mine) / sum(g[1] for g in base)
    return per_step * journal_steps * ratio


def spread(store: Store, cell: Cell, metric: str) -> np.ndarray:
    """``metric`` of every run the store holds of ``cell`` (its runs 0, 1, ... as drawn)."""
    return store.metric(cell._replace(runs=store.drawn(cell)), metric)


def row_powers(s: Survival, row: Row, e0: float, sd0: float, sd1: float, n_now: int, n: int) -> tuple[float, float]:
    """Design powers at n runs per arm (kept: Pr(unchanged); lost: Pr(vanished or reversed)), at the
    last look's z, from the spreads at n_now runs scaled by sqrt(n_now / n), with no credit for
    pairing (the sd of Delta e from the two sides' sds alone)."""
    k = math.sqrt(n_now / n)
    sd0, sd1 = sd0 * k, sd1 * k
    looks = s.test["looks"]
    return change_powers(e0, sd0, sd1, math.hypot(sd0, sd1), s.z(row, looks, looks), s.base.rule["change_margin"])


def design(s: Survival, store: Store, pilots: dict, ctxs: dict) -> dict:
    """Runs per row: the least multiple of 50 runs per arm whose design powers both reach the plan's
    power (``row_powers``), at most max_runs; then the budget (thread CPU if every row ran to its last
    look), the cheapest row first as v1's allocator did: a row whose runs do not fit is cut to the most
    that do (runs of its arms that another row draws cost nothing more)."""
    test, best = s.test, s.base.best
    info = []
    for row in s.rows:
        c = row.claim
        base_arms, changed_arms = arms(ctxs, row, False, 0), arms(ctxs, row, True, 0)
        x0 = [spread(store, cell, c.metric) for cell in base_arms]
        n_now = min(x.size for x in x0)
        x0 = [x[:n_now] for x in x0]
        e0, sd0 = gap_effect(*x0, best[c.metric]), delta_sd(*x0, best[c.metric])
        x1 = [spread(store, cell, c.metric)[:n_now] for cell in changed_arms] if row.physics_row else x0
        sd1 = delta_sd(*x1, best[c.metric]) if min(x.size for x in x1) >= 2 else sd0
        grid = list(range(50, test["max_runs"] + 1, 50)) or [test["max_runs"]]
        need = next((n for n in grid if min(row_powers(s, row, e0, sd0, sd1, n_now, n)) >= test["power"]), math.inf)
        counted = "steps" in tasks.get(c.task).protocol.metrics
        costs = {}
        for arm_cells in (base_arms, changed_arms):
            for cell, base_cell in zip(arm_cells, base_arms):
                steps = float(spread(store, base_cell, "steps").mean()) if counted else None
                costs[cell.key] = cost_per_run(cell.key, base_cell.key, pilots, steps)
        info.append({"row": row, "e0": e0, "sd0": sd0, "sd1": sd1, "n_now": n_now, "need": need, "costs": costs})
    budget, spent, have, runs = test["budget_cpu_hours"] * 3600, 0.0, {}, {}

    def extra(i: dict, n: int) -> float:
        return sum(max(0, n - max(have.get(k, 0), store.drawn(k))) * v for k, v in i["costs"].items())

    pending = list(info)
    while pending:
        i = min(pending, key=lambda i: extra(i, int(min(i["need"], test["max_runs"]))))
        n = int(min(i["need"], test["max_runs"]))
        while n > 50 and spent + extra(i, n) > budget:
            n -= 50
        spent += extra(i, n)
        for k in i["costs"]:
            have[k] = max(have.get(k, 0), n)
        runs[i["row"].id] = n
        pending.remove(i)
    cells = []
    for i in info:
        row, n, need = i["row"], runs[i["row"].id], i["need"]
        kept, lost = row_powers(s, row, i["e0"], i["sd0"], i["sd1"], i["n_now"], n)
        want = int(min(need, test["max_runs"]))
        cells.append(
            {
                "id": row.claim.id,
                "variant": row.change,
                "family": row.family,
                "runs": n,
                "need": need,
                "limit": "budget" if n < want else "max_runs" if not math.isfinite(need) else "",
                "e_base": i["e0"],
                "sd_base": i["sd0"],
                "sd_changed": i["sd1"],
                "spread_runs": i["n_now"],
                "power_kept": kept,
                "power_lost": lost,
                "cpu_s_per_run": {
                    f"{k.method} {dict(k.overrides).get('variant', k.physics)}": v for k, v in i["costs"].items()
                },
            }
        )
    pilot = {json.dumps(list(k)): v for k, v in pilots.items()}
    return {"budget_cpu_seconds": budget, "cpu_seconds": spent, "cells": cells, "pilot": pilot}


def pilot_of(design_file: Path) -> dict:
    """The pilot of an earlier design (its ``pilot``: cell -> [(cpu_s, steps)]), to design again
    without running it; ValueError naming the problem."""
    try:
        raw = json.loads(Path(design_file).read_text())["pilot"]
        return {
            Key(t, m, p, tuple(tuple(kv) for kv in o)): [tuple(g) for g in v]
            for (t, m, p, o), v in ((json.loads(k), v) for k, v in raw.items())
        }
    except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
        raise ValueError(f"--pilot {design_file}: not a design.json with its pilot ({e})") from None
