"""The decision: each row's relative change of e at each look, the looks run in turn, and the bootstrap's agreement."""

from __future__ import annotations

import math

import numpy as np

from analysis.stats.confirmatory import (
    change_draws,
    change_intervals,
    finite_sd,
    look_runs,
    relative_change,
    relative_verdict,
)
from analysis.store import Store
from analysis.survival.cells import arms, selected, row_runs, looks_of
from analysis.survival.plan import SMOKE, STOPS, Row, Survival


def decide(s: Survival, ctxs: dict, store: Store, row: Row, n: int, look: int, looks: int) -> dict:
    """The row at n runs per arm on both sides, at look ``look`` of ``looks``: plan v4's change rule."""
    c, base = row.claim, s.base
    (a0, b0), (a1, b1) = arms(ctxs, row, False, n), arms(ctxs, row, True, n)
    r = relative_change(
        *(store.metric(x, c.metric) for x in (a0, b0, a1, b1)),
        base.best[c.metric],
        s.z(row, look, looks),
        base.rule["change_margin"],
        base.knife_edge,
        tuple(base.doc["bounds"].get(c.metric, ())),
        base.rule["at_bound"],
    )
    return {"id": c.id, "variant": row.change, "task": c.task, "claim": c.text(), "family": row.family, **r}


def run_looks(s: Survival, ctxs: dict, store: Store, quick: bool) -> list[dict]:
    """The campaign: at each look, every open row's runs up to that look (in the plan's row order),
    then each open row decided; a decided row that is not knife-edge closes. One row per plan row
    (its last look's), with the look it closed at."""
    looks, rows = looks_of(s, quick), selected(s, quick)
    done: dict[str, dict] = {}
    for look in range(1, looks + 1):
        open_rows = [r for r in rows if r.id not in done]
        want = []
        for r in open_rows:
            n = look_runs(row_runs(s, r, quick), looks)[look - 1]
            want += [*arms(ctxs, r, False, n), *arms(ctxs, r, True, n)]
        store.ensure(want, label=f"look {look} of {looks}")
        for r in open_rows:
            n = look_runs(row_runs(s, r, quick), looks)[look - 1]
            d = decide(s, ctxs, store, r, n, look, looks)
            if look == looks or (d["verdict"] in STOPS and not d["knife_edge"]):
                done[r.id] = {**d, "look": look, "looks": looks, "verdict": SMOKE if quick else d["verdict"]}
                done[r.id]["rule_verdict"] = d["verdict"]  # the rule's own, also under --quick's smoke
    return [done[r.id] for r in rows]


BOOT_SEEDS, BOOT_DRAWS = 20, 2000  # the report's stability check of each verdict (decides nothing)


def bootstrap_agreement(s: Survival, ctxs: dict, store: Store, row: Row, r: dict, quick: bool) -> float:
    """The share of ``BOOT_SEEDS`` paired bootstraps (``change_draws``, ``BOOT_DRAWS`` each) whose sds,
    in place of the closed-form ones, give the row's verdict at the look it closed at: whether the
    verdict stands apart from how its sds are estimated. NaN where the row has no finite effect."""
    c, base = row.claim, s.base
    n = look_runs(row_runs(s, row, quick), r["looks"])[r["look"] - 1]
    x = [store.metric(cell, c.metric) for cell in (*arms(ctxs, row, False, n), *arms(ctxs, row, True, n))]
    z, rel, agree = s.z(row, r["look"], r["looks"]), base.rule["change_margin"], []
    for seed in range(BOOT_SEEDS):
        _, e0, e1, d0, d1 = change_draws(*x, base.best[c.metric], BOOT_DRAWS, seed)
        if not (np.isfinite(e0) and np.isfinite(e1)):
            return math.nan
        _, ci0, ci1, ci = change_intervals(e0, e1, finite_sd(d0), finite_sd(d1), finite_sd(d1 - d0), z)
        agree.append(relative_verdict(ci0[0], ci1[0], ci1[1], ci[0], ci[1], e0, rel) == r["rule_verdict"])
    return float(np.mean(agree))
