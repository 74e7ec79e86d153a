"""The cart-pole gap: how many trials Q-learning and Sarsa need on Eqs. (13)-(16) with 162 boxes
under each reading of what the paper leaves open, beside the paper's 649.88 and 558.92 (Table 5).

Readings: the temperature (constant 1e-4, 1e-3, 1e-2; and a schedule decaying from 0.1),
the initial Q (0, +1, -1), whether the successful trial is counted (trials vs trials - 1),
and the angle's units inside the equations (``angle_unit="deg"``: the state holds degrees,
as the paper writes, and only sin/cos convert them). None is picked because it matches.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from analysis.common import fmt, write_csv

METHODS = ("q", "sarsa")
PAPER = {"q": 649.88, "sarsa": 558.92}
READINGS = [
    ("default: constant T 1e-3, Q0 0, radians", {}),
    ("constant T 1e-4", {"t0": 1e-4, "t_min": 1e-4}),
    ("constant T 1e-2", {"t0": 1e-2, "t_min": 1e-2}),
    ("T from 0.1, x0.99 per trial, floor 1e-4", {"t0": 0.1, "t_decay": 0.99, "t_min": 1e-4}),
    ("initial Q +1", {"q_init": 1.0}),
    ("initial Q -1", {"q_init": -1.0}),
    ("angle in degrees inside the equations", {"angle_unit": "deg"}),
]


def _ctx(ctx):
    return replace(ctx, physics="equations")


def cells(ctx):
    ctx = _ctx(ctx)
    return [ctx.cell("cartpole", m, **o) for _, o in READINGS for m in METHODS]


def report(ctx, store) -> str:
    ctx = _ctx(ctx)
    rows, lines = [], ["### The cart-pole gap: readings of the paper\n",
                       "| reading | method | median trials [95% CI] | mean | failed runs | paper mean |",
                       "|---|---|---|---|---|---|"]
    from analysis.stats import bootstrap_ci

    for name, o in READINGS:
        for m in METHODS:
            t = store.metric(ctx.cell("cartpole", m, **o), "trials")
            f = store.metric(ctx.cell("cartpole", m, **o), "failed")
            lo, hi = bootstrap_ci(t, stat=np.median)
            rows.append({"reading": name, "method": m, "median": float(np.median(t)), "ci_low": lo, "ci_high": hi,
                         "mean": float(t.mean()), "failed": int(f.sum()), "runs": t.size, "paper": PAPER[m]})
            lines.append(f"| {name} | {m} | {fmt(float(np.median(t)))} [{fmt(lo)}, {fmt(hi)}] | {fmt(float(t.mean()))} "
                         f"| {int(f.sum())}/{t.size} | {PAPER[m]} |")
        if name.startswith("default"):
            for m in METHODS:
                t = store.metric(ctx.cell("cartpole", m), "trials")
                lines.append(f"| successful trial not counted | {m} | {fmt(float(np.median(t - 1)))} | "
                             f"{fmt(float((t - 1).mean()))} | | {PAPER[m]} |")
    write_csv(ctx.out / "cartpole_gap.csv", rows)
    return "\n".join(lines) + "\n"
