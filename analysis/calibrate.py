"""Fit the paper's open choices on its baseline rows: ``python -m analysis.calibrate``.

Calibrate on the baselines, test the claims held out. The six methods without backward
Q-learning (Tables 1, 3 and 5) are prior work that the paper re-runs; their rows are the
only targets here. Nothing here reads Tables 2, 4, 6, Figs. 5 or 13, or any backward-Q
method: those are the claims under test (``analysis.reproduce``).

The search is a declared grid per fit (``FITS``): every point is run ``--runs`` times
(with the seeds of the reproduction), and each row is scored by the objective

    loss(row) = sum over the row's columns of ((ours - paper) / scale)^2

with ``ours`` the mean over runs (for the cart-pole also the std of the trials, the
paper's "Std." column) and ``scale`` per column (``SCALES``): the paper's own value (a
squared relative error) for every column but the cumulative reward, whose scale is the
paper's LE (it moves one for one with LE and can be near 0). A relative error makes TS
and the success share weigh little (their values sit near 397 and 1): the fit is led
by the learning-phase columns, which the open choices move most. The paper tuned "the best parameters possibly
for different RL algorithms" (Example 1), so each method gets the grid point that is
best on its own row (ties: the first in grid order). A *reading* that every method of a
task shares (the mountain car's test policy and starts, the cart-pole's integration) is
the one whose rows' best losses sum lowest. Fits run in two stages: the fits that hold
the shared readings (with the scheduled methods Q, Sarsa and SA-Q) first, then the
other methods' fits (EQL, ESL, Adaptive Q) under the readings chosen.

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
from bqlmj.results import check_writable

BASELINES = {"cliffwalk": T1.paper, "mountaincar": T3.paper, "cartpole": T5.paper}
# our metric -> (the paper's column, scale of an error in it for one row)
SCALES = {
    "LE": ("LE", lambda row: row["LE"]),
    "cumulative": ("Cumulative", lambda row: row["LE"]),
    "TS": ("TS", lambda row: row["TS"]),
    "TLE": ("TLE", lambda row: row["TLE"]),
    "success": ("Success", lambda row: row["Success"]),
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
    """One fit: readings shared by its rows (``shared``) and, per row, a grid of values for
    that method's own open choices (``points``), scored on the paper's baseline rows.

    The paper tuned "the best parameters possibly for different RL algorithms" (Example 1),
    so every row gets its own values; a shared reading is the one whose summed loss, each
    row at its best own values, is lowest."""

    name: str
    task: str
    rows: tuple[str, ...]  # the baseline methods, each fitted on its own row
    metrics: tuple[str, ...]
    points: list[dict]
    shared: list[dict] = field(default_factory=lambda: [{}])
    stage: int = 2  # stage 1 holds the shared readings; stage 2 runs under them
    quick_points: int = 3  # --quick keeps the first few points and shared readings

    def candidates(self, quick: bool) -> list[dict]:
        return self.points[: self.quick_points] if quick else self.points

    def readings(self, quick: bool) -> list[dict]:
        return self.shared[:2] if quick else self.shared


SCHEDULES = grid(t0=[1.0, 2.0, 5.0, 10.0, 20.0], t_decay=[0.98, 0.99, 0.995, 0.998], t_min=[0.01, 0.2])
CONSTANT_T = grid(**{"t0,t_min,t_decay": [(t, t, 1.0) for t in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)]})
EQ4 = grid(c=[10.0, 30.0, 100.0, 300.0, 1000.0],
           **{"t_low,t_vlow": [(0.5, 0.05), (0.2, 0.02), (0.1, 0.01), (0.05, 0.005)]})
ADAPTIVE = grid(**{"th_p,th_n": [(1.0, -1.0), (10.0, -10.0), (100.0, -100.0)]}, adaptive_c=[1.0, 5.0, 20.0, 100.0],
                beta=[1.0, 3.0])
SCHEDULED = ("q", "sarsa", "sa-q")
CLIFF, MC = ("LE", "cumulative", "TS"), ("LE", "cumulative", "TLE", "success")

FITS = [
    Fit("cliff walk: temperature schedules", "cliffwalk", SCHEDULED, CLIFF, SCHEDULES, stage=1),
    Fit("mountain car: temperature schedules, test phase and starts", "mountaincar", SCHEDULED, MC, SCHEDULES,
        grid(test_policy=["greedy", "boltzmann"], starts=["full", "valley"]), stage=1),
    Fit("cart-pole: integration and temperatures", "cartpole", SCHEDULED, ("trials", "trials_std"), CONSTANT_T,
        grid(integrator=["explicit", "semi-implicit"]), stage=1, quick_points=2),
    Fit("cliff walk: Eq. (4)'s c and the fuzzy consequents", "cliffwalk", ("eql", "esl"), CLIFF, EQ4),
    Fit("cliff walk: Adaptive Q's constants", "cliffwalk", ("adaptive-q",), (*CLIFF, "success"), ADAPTIVE),
    Fit("mountain car: Eq. (4)'s c and the fuzzy consequents", "mountaincar", ("eql", "esl"), MC, EQ4),
    Fit("mountain car: Adaptive Q's constants", "mountaincar", ("adaptive-q",), MC, ADAPTIVE),
]


@dataclass
class Result:
    fit: Fit | None
    scored: dict = field(default_factory=dict)  # (row, reading index) -> [(loss, point)] in grid order
    readings: list[dict] = field(default_factory=lambda: [{}])

    def best_reading(self, fixed: dict | None = None) -> tuple[float, dict]:
        """The shared reading (agreeing with ``fixed``) whose rows' best losses sum lowest."""
        rows = sorted({r for r, _ in self.scored})
        ok = [i for i, rd in enumerate(self.readings) if all(rd.get(k, v) == v for k, v in (fixed or {}).items())]
        totals = [(sum(best(self.scored[r, i])[0] for r in rows), i) for i in ok]
        total, i = min(totals)
        return total, self.readings[i]

    def best_point(self, row: str, fixed: dict | None = None) -> tuple[float, dict]:
        i = self.readings.index(self.best_reading(fixed)[1])
        return best(self.scored[row, i])


def best(scored: list[tuple[float, dict]]) -> tuple[float, dict]:
    """The lowest-loss (loss, point); the first in grid order on ties."""
    return min(scored, key=lambda lp: lp[0])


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

    def base(self, fit: Fit, fixed: dict | None = None) -> dict:
        """The shared readings the task's stage-1 fit chose, for a stage-2 fit to run under."""
        for r in self.results.values():
            if r.fit.stage == 1 and r.fit.task == fit.task and fit.stage == 2:
                return dict(r.best_reading(fixed)[1])
        return {}

    def values(self, fit, reading, point, fixed=None):
        return {**self.base(fit, fixed), **reading, **point}

    def run_stage(self, stage: int, fixed_sets=({},)):
        fits = [f for f in FITS if f.stage == stage]
        cells = [self.cell(f.task, m, self.values(f, rd, p, fx)) for f in fits for fx in fixed_sets
                 for rd in f.readings(self.ctx.quick) for p in f.candidates(self.ctx.quick) for m in f.rows]
        self.store.ensure(cells, label=f"calibration stage {stage}")
        for f in fits:
            self.results[f.name] = self.score(f)

    def score(self, f: Fit, fixed: dict | None = None) -> Result:
        res = Result(f, readings=f.readings(self.ctx.quick))
        for i, rd in enumerate(res.readings):
            for m in f.rows:
                loss = lambda p, m=m, rd=rd: row_loss(  # noqa: E731
                    self.store, self.cell(f.task, m, self.values(f, rd, p, fixed)), m, f.metrics, f.task)
                res.scored[m, i] = fit_grid(f.candidates(self.ctx.quick), loss)
        return res

    def preset(self, fixed: dict | None = None) -> dict:
        """The preset document's tasks: each fit's shared reading (agreeing with ``fixed``)
        for every method of the task, and each row's best values for its method."""
        tasks: dict = {}
        for r in self.results.values():
            f = r.fit
            r = self.score(f, fixed) if fixed and f.stage == 2 else r
            entry = tasks.setdefault(f.task, {"all": {}, "methods": {}})
            entry["all"].update(r.best_reading(fixed)[1])
            for m in f.rows:
                entry["methods"].setdefault(m, {}).update(r.best_point(m, fixed)[1])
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
             "figure or claim is read. Objective and search: `analysis/calibrate.py`'s docstring.\n",
             "## Fitted values\n", "| fit | shared reading [summed loss] | row | its values | its loss |",
             "|---|---|---|---|---|"]
    for r in cal.results.values():
        f = r.fit
        total, reading = r.best_reading()
        for m in f.rows:
            loss, point = r.best_point(m)
            lines.append(f"| {f.name} | {_values(reading) or '–'} [{fmt(total, 3)}] | {m} | {_values(point)} | "
                         f"{fmt(loss, 3)} |")
        others = [f"{_values(rd)}: {fmt(sum(best(r.scored[m, i])[0] for m in f.rows), 3)}"
                  for i, rd in enumerate(r.readings) if rd and rd != reading]
        if others:
            lines.append(f"| {f.name}: the other readings | {'; '.join(others)} | | | |")
    lines += ["\n## The fit: ours beside the paper, baseline rows\n",
              "Each row at its fitted values under the fitted readings (paper-calibrated), the runs of the search "
              "(the reproduction re-runs them at the paper's run counts).\n",
              "| task | method | column | paper | ours | relative error |", "|---|---|---|---|---|---|"]
    for r in cal.results.values():
        f = r.fit
        reading = r.best_reading()[1]
        for m in f.rows:
            cell = cal.cell(f.task, m, cal.values(f, reading, r.best_point(m)[1]))
            for metric in f.metrics:
                col = SCALES[metric][0]
                paper, mine = BASELINES[f.task][m][col], ours(store, cell, metric)
                lines.append(f"| {f.task} | {m} | {col if metric != 'trials_std' else 'Std. trials'} | {fmt(paper)} | "
                             f"{fmt(mine)} | {fmt((mine - paper) / abs(paper) if paper else float('nan'), 2)} |")
    lines += ["\n## Every point's loss\n"]
    for r in cal.results.values():
        for (m, i), scored in r.scored.items():
            ranked = sorted(scored, key=lambda lp: lp[0])
            lines.append(f"**{r.fit.name}**, {m}, {_values(r.readings[i]) or 'no shared reading'} (best 5 of "
                         f"{len(ranked)}): " + "; ".join(f"{_values(p)} → {fmt(loss, 3)}" for loss, p in ranked[:5])
                         + "\n")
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
    try:  # before the search: a folder that cannot be written fails now, not after 10 minutes
        for folder in (args.out, args.presets):
            check_writable(folder)
    except OSError as e:
        print(f"analysis.calibrate: error: {folder} cannot be written: {e.strerror or e}", file=sys.stderr)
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
                             "tasks": cal.preset()},
        "literal": {"name": "literal", "description": "paper-calibrated, but with what the paper writes where it "
                    "writes it: the cart-pole integrated as Eqs. (13), (15) (explicit Euler), its temperatures "
                    "fitted under that reading", "tasks": cal.preset({"integrator": "explicit"})},
    }
    wall = time.perf_counter() - t0
    for name, doc in presets.items():
        atomic(args.presets / f"{name}.json", json.dumps(doc, indent=2) + "\n")
    atomic(args.out / "calibration.md", report(cal, {k: v["tasks"] for k, v in presets.items()}, wall, argv))
    print(f"calibration: {args.out / 'calibration.md'}; presets in {args.presets} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
