"""Fit the paper's open choices on its baseline rows: ``python -m analysis.calibrate``.

Calibrate on the baselines, test the claims held out. The six methods without backward
Q-learning (Tables 1, 3 and 5) are prior work that the paper re-runs; their rows are the
only targets here. Nothing here reads Tables 2, 4, 6, Figs. 5 or 13, or any backward-Q
method: those are the claims under test (``analysis.reproduce``).

The search is a declared grid per fit (``FITS``): every point is run ``--runs`` times
(with the seeds of the reproduction, so a fitted row's runs are the runs it is judged
on), and scored by the objective

    loss = sum over the fit's rows and columns of ((ours - paper) / scale)^2

with ``ours`` the mean over runs (for the cart-pole also the std of the trials, the
paper's "Std." column) and ``scale`` per column (``SCALES``): the paper's own value for
LE, TLE, trials and their std; the paper's LE for the cumulative reward (which moves
one for one with LE); 10 steps for TS (its floor is 397, so a relative error hides
everything); 0.05 for the success share. The lowest loss wins; ties go to the first
point in grid order. Fits run in two stages: the readings that every method shares
(the mountain car's test phase, the cart-pole's integration) are fitted first, on
Q-learning and Sarsa, and the method-specific fits are run under them.

Writes ``bqlmj/presets/paper-calibrated.json`` (the fitted values), ``literal.json``
(the same, but the cart-pole integrated as Eqs. 13 and 15 are written, with its
temperatures fitted under that reading) and ``--out/calibration.md`` (every fitted
value, ours beside the paper for every baseline row, every point's loss, the cost).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from analysis.common import Context, Store, atomic, fmt
from analysis.table1 import TABLE as T1
from analysis.table3 import TABLE as T3
from analysis.table5 import TABLE as T5
from bqlmj.config import PRESET_DIR
from bqlmj.executor import EXECUTORS, Executor

BASELINES = {"cliffwalk": T1.paper, "mountaincar": T3.paper, "cartpole": T5.paper}
# our metric -> (the paper's column, scale of an error in it for one row)
SCALES = {
    "LE": ("LE", lambda row: row["LE"]),
    "cumulative": ("Cumulative", lambda row: row["LE"]),
    "TS": ("TS", lambda row: 10.0),
    "TLE": ("TLE", lambda row: row["TLE"]),
    "success": ("Success", lambda row: 0.05),
    "trials": ("Trial", lambda row: row["Trial"]),
    "trials_std": ("Std.", lambda row: row["Std."]),
}
RUNS = {"cliffwalk": 40, "mountaincar": 20, "cartpole": 20}  # per grid point and row
QUICK_RUNS = {"cliffwalk": 3, "mountaincar": 2, "cartpole": 2}


def grid(**axes) -> list[dict]:
    """Every combination of the axes' values, in order; an axis named "a,b" sets both
    fields from a tuple (a constant temperature: ``{"t0,t_min": [(T, T), ...]}``)."""
    points = []
    for combo in itertools.product(*axes.values()):
        point = {}
        for name, value in zip(axes, combo):
            names = name.split(",")
            point.update(zip(names, value if len(names) > 1 else (value,)))
        points.append(point)
    return points


@dataclass
class Fit:
    """One fit: a grid of values for some open choices, scored on some baseline rows."""

    name: str
    task: str
    rows: tuple[str, ...]  # the baseline methods whose rows it is fitted on
    metrics: tuple[str, ...]
    points: list[dict]
    scope: tuple[str, ...] | None = None  # the methods the values go to (None: every method of the task)
    stage: int = 2  # stage 1: readings every method shares; stage 2 runs under them
    quick_points: int = 3  # --quick keeps the first few points

    def candidates(self, quick: bool) -> list[dict]:
        return self.points[: self.quick_points] if quick else self.points


SCHEDULES = grid(t0=[0.5, 1.0, 2.0, 5.0], t_decay=[0.95, 0.98, 0.99, 0.995, 0.998], t_min=[0.01, 0.05, 0.2])
CONSTANT_T = [(t, t) for t in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)]
EQ4 = grid(c=[1.0, 3.0, 10.0, 30.0, 100.0], **{"t_low,t_vlow": [(0.5, 0.05), (0.2, 0.02), (0.1, 0.01)]})
ADAPTIVE = grid(**{"th_p,th_n": [(1.0, -1.0), (10.0, -10.0), (100.0, -100.0)]}, adaptive_c=[1.0, 5.0, 20.0, 100.0],
                beta=[1.0, 3.0])

FITS = [
    Fit("cliff walk: temperature schedule", "cliffwalk", ("q", "sarsa"), ("LE", "cumulative", "TS"), SCHEDULES,
        stage=1),
    Fit("cliff walk: SA-Q's schedule", "cliffwalk", ("sa-q",), ("LE", "cumulative", "TS"), SCHEDULES, ("sa-q",)),
    Fit("cliff walk: Eq. (4)'s c and the fuzzy consequents", "cliffwalk", ("eql", "esl"), ("LE", "cumulative", "TS"),
        EQ4, ("eql", "esl")),
    Fit("cliff walk: Adaptive Q's constants", "cliffwalk", ("adaptive-q",), ("LE", "cumulative", "TS", "success"),
        ADAPTIVE, ("adaptive-q",)),
    Fit("mountain car: temperature schedule and test phase", "mountaincar", ("q", "sarsa"),
        ("LE", "cumulative", "TLE", "success"), [{**s, "test_policy": tp} for tp in ("greedy", "boltzmann") for s in SCHEDULES], stage=1),
    Fit("mountain car: SA-Q's schedule", "mountaincar", ("sa-q",), ("LE", "cumulative", "TLE", "success"), SCHEDULES,
        ("sa-q",)),
    Fit("mountain car: Eq. (4)'s c and the fuzzy consequents", "mountaincar", ("eql", "esl"),
        ("LE", "cumulative", "TLE", "success"), EQ4, ("eql", "esl")),
    Fit("mountain car: Adaptive Q's constants", "mountaincar", ("adaptive-q",), ("LE", "cumulative", "TLE", "success"),
        ADAPTIVE, ("adaptive-q",)),
    Fit("cart-pole: integration and temperature", "cartpole", ("q", "sarsa"), ("trials", "trials_std"),
        grid(integrator=["explicit", "semi-implicit"], **{"t0,t_min": CONSTANT_T}), stage=1, quick_points=2),
    Fit("cart-pole: SA-Q's temperature", "cartpole", ("sa-q",), ("trials", "trials_std"),
        grid(integrator=["explicit", "semi-implicit"], **{"t0,t_min": CONSTANT_T}), ("sa-q",), quick_points=2),
]
SHARED = ("integrator",)  # the readings whose fitted value a stage-2 fit must keep (it is in its grid too)


@dataclass
class Result:
    fit: Fit
    scored: list[tuple[float, dict]] = field(default_factory=list)  # (loss, point), grid order

    def best(self, fixed: dict | None = None) -> tuple[float, dict]:
        """The lowest-loss point among those that agree with ``fixed``; first on ties."""
        ok = [(loss, p) for loss, p in self.scored if all(p.get(k, v) == v for k, v in (fixed or {}).items())]
        return min(ok, key=lambda lp: lp[0])


def fit_grid(points: list[dict], loss) -> list[tuple[float, dict]]:
    """Score every point with ``loss(point)``; NaN scores count as infinitely bad."""
    out = []
    for p in points:
        v = float(loss(p))
        out.append((v if np.isfinite(v) else float("inf"), p))
    return out


def ours(store, cell, metric) -> float:
    if metric == "trials_std":
        return float(np.std(store.metric(cell, "trials"), ddof=1))
    v = store.metric(cell, metric)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def row_loss(store, cell, method, metrics, task) -> float:
    paper = BASELINES[task][method]
    total = 0.0
    for m in metrics:
        col, scale = SCALES[m]
        total += ((ours(store, cell, m) - paper[col]) / scale(paper)) ** 2
    return total


class Calibration:
    def __init__(self, ctx: Context, store: Store, runs: dict):
        self.ctx, self.store, self.runs = ctx, store, runs
        self.results: dict[str, Result] = {}

    def cell(self, task, method, values):
        return self.ctx.cell(task, method, runs=self.runs[task], preset="uncalibrated", **values)

    def base(self, fit: Fit) -> dict:
        """What the stage-1 fits of the task fixed, for a stage-2 fit to run under."""
        out = {}
        for r in self.results.values():
            if r.fit.stage == 1 and r.fit.task == fit.task:
                out.update({k: v for k, v in r.best()[1].items() if k in SHARED or k == "test_policy"})
        return out

    def point_values(self, fit, point):
        return {**{k: v for k, v in self.base(fit).items() if k not in point}, **point}

    def run_stage(self, stage: int):
        fits = [f for f in FITS if f.stage == stage]
        cells = [self.cell(f.task, m, self.point_values(f, p)) for f in fits for p in f.candidates(self.ctx.quick)
                 for m in f.rows]
        self.store.ensure(cells, label=f"calibration stage {stage}")
        for f in fits:
            loss = lambda p, f=f: sum(row_loss(self.store, self.cell(f.task, m, self.point_values(f, p)), m,  # noqa: E731
                                               f.metrics, f.task) for m in f.rows)
            self.results[f.name] = Result(f, fit_grid(f.candidates(self.ctx.quick), loss))

    def preset(self, name: str, fixed: dict | None = None) -> dict:
        """The preset document: every fit's best point (agreeing with ``fixed``)."""
        tasks: dict = {}
        for r in self.results.values():
            f = r.fit
            keep = {k: v for k, v in (fixed or {}).items() if k in f.points[0]}
            point = dict(r.best(keep)[1])
            entry = tasks.setdefault(f.task, {"all": {}, "methods": {}})
            if f.scope is None:
                entry["all"].update(point)
            else:
                shared = {k: point.pop(k) for k in SHARED if k in point}
                for m in f.scope:
                    entry["methods"].setdefault(m, {}).update(point)
                if any(entry["all"].get(k, v) != v for k, v in shared.items()):
                    raise AssertionError(f"{f.name}: its shared reading differs from stage 1's")
        return tasks


def report(cal: Calibration, presets: dict, wall: float, argv) -> str:
    ctx, store = cal.ctx, cal.store
    lines = ["# Calibration of the open choices on the paper's baseline rows\n",
             f"Command: `python -m analysis.calibrate {' '.join(argv)}`  ",
             f"Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {platform.machine()}, {os.cpu_count()} cores; "
             f"workers {ctx.workers}; {len(store.results)} runs in {wall:.0f} s wall ({store.wall:.0f} s running).  ",
             f"Runs per grid point and row: {cal.runs}; seeds: run k uses SeedSequence({ctx.seed}, spawn_key=(k,)); "
             f"{'QUICK MODE: a smoke test of the machinery, not a calibration' if ctx.quick else 'full grids'}.\n",
             "Fitted only on Tables 1, 3, 5 (the six methods without backward Q-learning); no backward-Q row, "
             "figure or claim is read. Objective and search: `analysis/calibrate.py`'s docstring.\n"]
    lines += ["## Fitted values\n", "| fit | rows | points | best loss | values (paper-calibrated) | literal |",
              "|---|---|---|---|---|---|"]
    for r in cal.results.values():
        f = r.fit
        loss, point = r.best()
        lit_keep = {"integrator": "explicit"} if "integrator" in f.points[0] else {}
        lloss, lpoint = r.best(lit_keep)
        lit = "same" if lpoint == point else f"{_values(lpoint)} (loss {fmt(lloss, 3)})"
        lines.append(f"| {f.name} | {', '.join(f.rows)} | {len(r.scored)} | {fmt(loss, 3)} | {_values(point)} | {lit} |")
    lines += ["\n## The fit: ours beside the paper, baseline rows\n",
              "Each row at its fitted values (paper-calibrated), the runs of the search.\n",
              "| task | method | column | paper | ours (mean over runs) |", "|---|---|---|---|---|"]
    for r in cal.results.values():
        f = r.fit
        point = r.best()[1]
        for m in f.rows:
            cell = cal.cell(f.task, m, cal.point_values(f, point))
            for metric in f.metrics:
                col = SCALES[metric][0]
                lines.append(f"| {f.task} | {m} | {col if metric != 'trials_std' else 'Std. trials'} | "
                             f"{fmt(BASELINES[f.task][m][col])} | {fmt(ours(store, cell, metric))} |")
    lines += ["\n## Every point's loss\n"]
    for r in cal.results.values():
        ranked = sorted(r.scored, key=lambda lp: lp[0])
        lines.append(f"**{r.fit.name}** (best 10 of {len(ranked)}): " +
                     "; ".join(f"{_values(p)} → {fmt(loss, 3)}" for loss, p in ranked[:10]) + "\n")
    lines.append("\n## Presets written\n\n```json\n" + json.dumps(presets, indent=1) + "\n```\n")
    return "\n".join(lines)


def _values(point: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items())


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m analysis.calibrate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny grids, 2-3 runs, small budgets: a smoke test")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=Path("analysis/report"))
    ap.add_argument("--presets", type=Path, default=PRESET_DIR, help="where to write the preset files")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--executor", choices=EXECUTORS, default="local")
    ap.add_argument("--ray-address")
    ap.add_argument("--runs-scale", type=float, default=1.0, help="multiply the runs per grid point")
    args = ap.parse_args(argv)
    if args.workers < 1 or not args.runs_scale > 0:
        print("analysis.calibrate: error: --workers must be >= 1 and --runs-scale > 0", file=sys.stderr)
        return 2
    runs = QUICK_RUNS if args.quick else {t: max(2, round(n * args.runs_scale)) for t, n in RUNS.items()}
    ctx = Context(quick=args.quick, workers=args.workers, out=args.out, seed=args.seed, executor=args.executor,
                  ray_address=args.ray_address)
    store = Store(ctx)
    t0 = time.perf_counter()
    cal = Calibration(ctx, store, runs)
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            cal.run_stage(1)
            cal.run_stage(2)
    except KeyboardInterrupt:
        print("analysis.calibrate: interrupted; nothing written", file=sys.stderr)
        return 130
    presets = {
        "paper-calibrated": {"name": "paper-calibrated", "description": "fitted by analysis.calibrate on the "
                             "baseline rows of Tables 1, 3, 5 (see analysis/report/calibration.md)",
                             "tasks": cal.preset("paper-calibrated")},
        "literal": {"name": "literal", "description": "paper-calibrated, but with what the paper writes where it "
                    "writes it: the cart-pole integrated as Eqs. (13), (15) (explicit Euler), its temperatures "
                    "fitted under that reading", "tasks": cal.preset("literal", {"integrator": "explicit"})},
    }
    wall = time.perf_counter() - t0
    args.presets.mkdir(parents=True, exist_ok=True)
    for name, doc in presets.items():
        atomic(args.presets / f"{name}.json", json.dumps(doc, indent=2) + "\n")
    atomic(args.out / "calibration.md", report(cal, {k: v["tasks"] for k, v in presets.items()}, wall, argv))
    print(f"calibration: {args.out / 'calibration.md'}; presets in {args.presets} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
