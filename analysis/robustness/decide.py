"""The decision: each cell's change of e from the base to the variant, with its verdict, power and MDE."""

from __future__ import annotations

import math

import numpy as np

from analysis.robustness.cells import arms, selected, counts
from analysis.robustness.plan import SMOKE, Study
from analysis.stats.confirmatory import change_effect
from analysis.store import Context, Store


def decide(study: Study, ctx: Context, store: Store, quick: bool = False) -> list[dict]:
    """One row per cell (claim x variant): e on the base and on the variant, Delta e, the verdict,
    the cell's own power and MDE."""
    base, test = study.base_plan, study.test
    rows = []
    for c, v in selected(study, quick):
        n0, n1 = counts(study, c, v, quick)
        (a0, b0), (a1, b1) = arms(ctx, c, "", n0), arms(ctx, c, v, n1)
        r = change_effect(
            store.metric(a0, c.metric),
            store.metric(b0, c.metric),
            store.metric(a1, c.metric),
            store.metric(b1, c.metric),
            base.best[c.metric],
            study.z(c.task),
            test["margin"],
            test["power"],
            test["n_boot"],
            bounds=tuple(base.doc["bounds"].get(c.metric, ())),
        )
        secs = [x.get("time_s", 0.0) for cell in (a1, b1) for x in store.rows(cell)]
        rows.append(
            {
                "id": c.id,
                "task": c.task,
                "claim": c.text(),
                "variant": v,
                "m": study.m(c.task),
                **r,
                "verdict": SMOKE if quick else r["verdict"],
                "seconds_per_run": float(np.mean(secs)) if secs else math.nan,
            }
        )
    return rows
