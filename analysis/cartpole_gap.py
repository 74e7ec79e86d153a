"""The cart-pole gap: how many trials Q-learning and Sarsa need on Eqs. (13)-(16) with 162 boxes
under each reading of what the paper leaves open, beside the paper's 649.88 and 558.92 (Table 5).

Each reading changes one thing of the session's preset: the integration (explicit Euler as
Eqs. 13 and 15 are written, or semi-implicit as MuJoCo's Euler), the temperature (constant
1e-4, 1e-3, 1e-2; a schedule decaying from 0.1), the initial Q (+1, -1), the angle's units
inside the equations (``angle_unit="deg"``: the state holds degrees, as the paper writes,
and only sin/cos convert them). Two readings of the metric are computed from the preset's
own runs: the successful trial not counted (trials - 1), and "upright for 120,000 time
steps" read as cumulative steps (the trial in which the run's total of steps reaches
120,000, or the run's last trial). The preset's own values were fitted on Table 5
(``analysis/calibrate.py``); the rest are shown beside it, none picked here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from analysis.common import fmt, write_csv

METHODS = ("q", "sarsa")
PAPER = {"q": 649.88, "sarsa": 558.92}
PAPER_STD = {"q": 151.88, "sarsa": 198.84}
READINGS = [
    ("the preset's reading", {}),
    ("explicit Euler (Eqs. 13, 15 as written)", {"integrator": "explicit"}),
    ("semi-implicit Euler (MuJoCo's order)", {"integrator": "semi-implicit"}),
    ("constant T 1e-4", {"t0": 1e-4, "t_min": 1e-4, "t_decay": 1.0}),
    ("constant T 1e-3", {"t0": 1e-3, "t_min": 1e-3, "t_decay": 1.0}),
    ("constant T 1e-2", {"t0": 1e-2, "t_min": 1e-2, "t_decay": 1.0}),
    ("T from 0.1, x0.99 per trial, floor 1e-4", {"t0": 0.1, "t_decay": 0.99, "t_min": 1e-4}),
    ("initial Q +1", {"q_init": 1.0}),
    ("initial Q -1", {"q_init": -1.0}),
    ("angle in degrees inside the equations (explicit Euler)", {"angle_unit": "deg", "integrator": "explicit"}),
]
SUCCESS_STEPS = 120_000


def cumulative_trials(curve, target=SUCCESS_STEPS) -> int:
    """The trial (from 1) in which the run's total of steps reaches ``target``; the run's
    number of trials if it never does."""
    total = np.cumsum(np.asarray(curve, dtype=np.int64))
    hit = np.nonzero(total >= target)[0]
    return int(hit[0]) + 1 if hit.size else int(total.size)


def _ctx(ctx):
    return replace(ctx, physics="equations")


def cells(ctx):
    ctx = _ctx(ctx)
    return [ctx.cell("cartpole", m, **o) for _, o in READINGS for m in METHODS]


def report(ctx, store) -> str:
    ctx = _ctx(ctx)
    from analysis.stats.exploratory import bootstrap_ci

    rows = []
    lines = [
        f"### The cart-pole gap: readings of the paper (preset `{ctx.preset}`)\n",
        "| reading | method | median trials [95% CI] | mean ± std | failed runs | paper mean ± std |",
        "|---|---|---|---|---|---|",
    ]

    def add(name, m, t, failed):
        lo, hi = bootstrap_ci(t, stat=np.median)
        rows.append(
            {
                "reading": name,
                "method": m,
                "median": float(np.median(t)),
                "ci_low": lo,
                "ci_high": hi,
                "mean": float(t.mean()),
                "std": float(t.std(ddof=1)),
                "failed": failed,
                "runs": t.size,
                "paper": PAPER[m],
                "paper_std": PAPER_STD[m],
            }
        )
        lines.append(
            f"| {name} | {m} | {fmt(float(np.median(t)))} [{fmt(lo)}, {fmt(hi)}] | {fmt(float(t.mean()))} ± "
            f"{fmt(float(t.std(ddof=1)), 3)} | {failed if failed is not None else ''}"
            f"{f'/{t.size}' if failed is not None else ''} | {PAPER[m]} ± {PAPER_STD[m]} |"
        )

    for name, o in READINGS:
        for m in METHODS:
            cell = ctx.cell("cartpole", m, **o)
            add(name, m, store.metric(cell, "trials"), int(store.metric(cell, "failed").sum()))
        if not o:
            for m in METHODS:
                cell = ctx.cell("cartpole", m)
                add("the preset's runs, successful trial not counted", m, store.metric(cell, "trials") - 1, None)
            for m in METHODS:
                curves = [r["curve"] for r in store.rows(ctx.cell("cartpole", m))]
                add(
                    "the preset's runs, 120,000 cumulative steps",
                    m,
                    np.array([cumulative_trials(c) for c in curves], dtype=float),
                    None,
                )
    write_csv(ctx.out / "cartpole_gap.csv", rows)
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    from analysis.common import section_only

    raise SystemExit(section_only("cartpole_gap", __doc__))
