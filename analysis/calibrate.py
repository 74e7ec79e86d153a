"""Fit the paper's open choices on its baseline rows: ``python -m analysis.calibrate``.

Calibrate on the baselines, test the claims held out. The six methods without backward
Q-learning (Tables 1, 3 and 5) are prior work that the paper re-runs; their rows are the
only targets here. Nothing here reads Tables 2, 4, 6, Figs. 5 or 13, or any backward-Q
method: those are the claims under test (``analysis.reproduce``).

The search, its columns, scales and weights are the plan's ``[calibration]`` section
(``analysis/plan.toml``), fixed with the rest of the confirmatory plan. Every grid point is
run ``runs`` times (with the seeds of the reproduction), and each row is scored by

    loss(row) = sum over the row's columns of weight * rho((ours - paper) / scale)

over every column the paper reports for that row: LE, its Std., cumulative reward, TS and
steps from P (cliff), TLE (mountain car), success, the cart-pole's trials and their Std.
``scale`` is the paper's standard error of the row ("se": its Std. over the root of its run
count, for LE, the cumulative reward, which moves one for one with LE, and the trials), a
share of the paper's own value ("10%"; "paper": all of it), another column of the row, or a
number in the column's units (TS 10 steps, success 0.05, P 1 step: near their bounds a
relative error would weigh nothing). rho is the plan's ``loss``: "square" (plans v1-v2), or
"cauchy", log(1 + e^2) (v3), which grows with log |e| past one scale, so that a column no grid
point reaches (the cliff walk's Std. of LE, plan v2's dominant term) cannot dominate the
columns that can be met; the spreads also weigh a tenth of a mean. The paper tuned "the best
parameters possibly for different RL algorithms" (Example 1), so each method gets the grid
point that is best on its own row (ties: the first in grid order). A *reading* that every
method of a task shares (the mountain car's test policy, starts and test starts, the
cart-pole's integration) is the one whose rows' best losses sum lowest; the report says which
columns another reading would fit better. Fits run in two stages: the fits that hold the
shared readings (with the scheduled methods Q, Sarsa and SA-Q) first, then the other
methods' fits (EQL, ESL, Adaptive Q) under the readings chosen.

Writes ``bqlmj/presets/paper-calibrated.json`` (the fitted values), ``literal.json``
(the same, but the cart-pole integrated as Eqs. 13 and 15 are written, with its
temperatures fitted under that reading) and ``--out/calibration.md`` (every fitted
value, ours beside the paper for every baseline row, every point's loss, the cost).
``--quick`` (a smoke test) writes both into ``calibration-quick/`` unless told otherwise.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis.store import PAPER_RUNS, Context, Store
from analysis.common import atomic, fmt
from analysis.campaign import execution_arguments, stop_reason
from analysis.plan import PLAN
from analysis.plan import load as load_plan
from analysis.paper import COLUMN
from analysis.paper_table import T1, T3, T5
from bqlmj.config import PRESET_DIR
from bqlmj.executor import RUN_FAULTS, Executor
from bqlmj.results import check_writable

BASELINES = {"cliffwalk": T1.paper, "mountaincar": T3.paper, "cartpole": T5.paper}
QUICK_POINT_RUNS = {"cliffwalk": 3, "mountaincar": 2, "cartpole": 2}  # --quick: runs per grid point and row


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


def _axes(spec: dict) -> dict:
    """A plan grid's axes: lists of values; an axis "a,b" takes lists of pairs."""
    return {k: [tuple(v) if isinstance(v, list) else v for v in vals] for k, vals in spec.items()}


def fits(cal: dict) -> list[Fit]:
    """The plan's fits (``[[calibration.fit]]``): each names its task, rows, grid and, for
    stage 1, the readings every method of the task shares."""
    out = []
    for f in cal["fit"]:
        grids = [grid(**_axes(g)) for g in f["grids"]]
        shared = grid(**_axes(cal["readings"][f["task"]])) if f.get("readings") else [{}]
        out.append(
            Fit(
                f["name"],
                f["task"],
                tuple(f["rows"]),
                tuple(cal["columns"][f["task"]]),
                [p for g in grids for p in g],
                shared,
                stage=f.get("stage", 2),
                quick_points=f.get("quick_points", 3),
            )
        )
    return out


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
    """Our value of a column: the mean over runs, or the spread (ddof 1) of LE or the trials."""
    if metric in ("trials_std", "LE_std"):
        return float(np.std(store.metric(cell, metric.removesuffix("_std")), ddof=1))
    v = store.metric(cell, metric)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def scale_of(cal: dict, metric: str, paper: dict, task: str) -> float:
    """A column's scale (the plan's ``scales``): "paper" (its own value: a relative error), "se"
    (the paper's standard error of the row, its Std. over the root of its runs), "10%" (a
    share of its own value), another column's name (that column's value), or a number."""
    scale, value = cal["scales"][metric], paper[COLUMN[metric]]
    if scale == "paper":
        return abs(value)
    if scale == "se":
        return paper["Std."] / math.sqrt(PAPER_RUNS[task])
    if isinstance(scale, str) and scale.endswith("%"):
        return abs(value) * float(scale[:-1]) / 100
    if isinstance(scale, str):
        return abs(paper[COLUMN[scale]])
    return float(scale)


def column_error(cal: dict, metric: str, paper: dict, mine: float, task: str) -> float | None:
    """(ours - paper) / scale for one column, or None where the paper gives no value."""
    if paper.get(COLUMN[metric]) is None:
        return None
    return (mine - paper[COLUMN[metric]]) / scale_of(cal, metric, paper, task)


LOSSES = {
    "square": lambda e: e * e,  # plan v1-v2: a column far off dominates the sum
    "cauchy": lambda e: math.log1p(e * e),  # v3: grows as log |e| past 1, so no column dominates
}


def row_loss(cal: dict, store, cell, method, metrics, task) -> float:
    """sum over the row's columns of weight * loss((ours - paper) / scale) (the plan's objective:
    ``loss`` "square" or "cauchy")."""
    paper, loss = BASELINES[task][method], LOSSES[cal.get("loss", "square")]
    total = 0.0
    for m in metrics:
        err = column_error(cal, m, paper, ours(store, cell, m), task)
        if err is not None:
            total += cal["weights"][m] * loss(err)
    return total


class Calibration:
    def __init__(self, ctx: Context, store: Store, runs: dict, cal: dict):
        self.ctx, self.store, self.runs, self.cal = ctx, store, runs, cal
        self.fits = fits(cal)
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
        fits = [f for f in self.fits if f.stage == stage]
        cells = [
            self.cell(f.task, m, self.values(f, rd, p, fx))
            for f in fits
            for fx in fixed_sets
            for rd in f.readings(self.ctx.quick)
            for p in f.candidates(self.ctx.quick)
            for m in f.rows
        ]
        self.store.ensure(cells, label=f"calibration stage {stage}")
        for f in fits:
            self.results[f.name] = self.score(f)

    def score(self, f: Fit, fixed: dict | None = None) -> Result:
        res = Result(f, readings=f.readings(self.ctx.quick))
        for i, rd in enumerate(res.readings):
            for m in f.rows:
                loss = lambda p, m=m, rd=rd: row_loss(  # noqa: E731
                    self.cal, self.store, self.cell(f.task, m, self.values(f, rd, p, fixed)), m, f.metrics, f.task
                )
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


def report(cal: Calibration, presets: dict, wall: float, argv, plan) -> str:
    ctx, store = cal.ctx, cal.store
    lines = [
        "# Calibration of the open choices on the paper's baseline rows\n",
        f"Command: `python -m analysis.calibrate {' '.join(argv)}`  ",
        f"Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {platform.machine()}, {os.cpu_count()} cores; "
        f"workers {ctx.workers}; {len(store.results)} runs in {wall:.0f} s wall ({store.wall:.0f} s running).  ",
        f"Runs per grid point and row: {cal.runs}; seeds: run k uses SeedSequence({ctx.seed}, spawn_key=(k,)); "
        f"{'QUICK MODE: a smoke test of the machinery, not a calibration' if ctx.quick else 'full grids'}.\n",
        f"Plan: `{plan.path.name}` sha256 `{plan.sha256}`"
        f" ({'frozen in commit ' + plan.frozen_in() if plan.frozen_in() else 'not committed as it is'}): its "
        "`[calibration]` section holds the grids, readings, columns, scales and weights run here.\n",
        "Fitted only on Tables 1, 3, 5 (the six methods without backward Q-learning); no backward-Q row, "
        "figure or claim is read. Objective and search: `analysis/calibrate.py`'s docstring.\n",
        "## Fitted values\n",
        "| fit | shared reading [summed loss] | row | its values | its loss |",
        "|---|---|---|---|---|",
    ]
    for r in cal.results.values():
        f = r.fit
        total, reading = r.best_reading()
        for m in f.rows:
            loss, point = r.best_point(m)
            lines.append(
                f"| {f.name} | {_values(reading) or '–'} [{fmt(total, 3)}] | {m} | {_values(point)} | {fmt(loss, 3)} |"
            )
        others = [
            f"{_values(rd)}: {fmt(sum(best(r.scored[m, i])[0] for m in f.rows), 3)}"
            for i, rd in enumerate(r.readings)
            if rd and rd != reading
        ]
        if others:
            lines.append(f"| {f.name}: the other readings | {'; '.join(others)} | | | |")
    lines += [
        "\n## The fit: ours beside the paper, baseline rows\n",
        "Each row at its fitted values under the fitted readings (paper-calibrated), the runs of the search "
        "(the reproduction re-runs them at the paper's run counts). *error* is (ours - paper) / scale, the "
        f"term the objective takes ({cal.cal.get('loss', 'square')}) and weighs (scales and weights: the plan's "
        "`[calibration]`); within: |error| <= 1, the paper's own standard error where it prints a Std. "
        "(scale se), else the scale; a column the paper leaves empty for a row is not fitted.\n",
        "| task | method | column | paper | ours | error (in scales) | within |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in cal.results.values():
        f = r.fit
        reading = r.best_reading()[1]
        for m in f.rows:
            cell = cal.cell(f.task, m, cal.values(f, reading, r.best_point(m)[1]))
            for metric in f.metrics:
                paper = BASELINES[f.task][m].get(COLUMN[metric])
                mine = ours(store, cell, metric)
                err = column_error(cal.cal, metric, BASELINES[f.task][m], mine, f.task)
                within = "–" if err is None else "yes" if abs(err) <= 1 else "**no**"
                lines.append(
                    f"| {f.task} | {m} | {metric} | {fmt(paper)} | {fmt(mine)} | "
                    f"{fmt(err, 2) if err is not None else 'not fitted'} | {within} |"
                )
    lines += ["\n## Which columns conflict\n", *conflicts(cal)]
    lines += ["\n## Every point's loss\n"]
    for r in cal.results.values():
        for (m, i), scored in r.scored.items():
            ranked = sorted(scored, key=lambda lp: lp[0])
            lines.append(
                f"**{r.fit.name}**, {m}, {_values(r.readings[i]) or 'no shared reading'} (best 5 of "
                f"{len(ranked)}): " + "; ".join(f"{_values(p)} → {fmt(loss, 3)}" for loss, p in ranked[:5]) + "\n"
            )
    lines.append("\n## Presets written\n\n```json\n" + json.dumps(presets, indent=1) + "\n```\n")
    return "\n".join(lines)


def conflicts(cal: Calibration) -> list[str]:
    """Per shared reading of a stage-1 fit: for each column, the reading that fits that column
    best (its rows at their best values under each reading), beside the joint best."""
    out = []
    for r in cal.results.values():
        f = r.fit
        if len(r.readings) < 2:
            continue
        joint = r.best_reading()[1]
        per = {}
        for metric in f.metrics:
            scores = []
            for i, rd in enumerate(r.readings):
                total = 0.0
                for m in f.rows:
                    cell = cal.cell(f.task, m, cal.values(f, rd, best(r.scored[m, i])[1]))
                    err = column_error(cal.cal, metric, BASELINES[f.task][m], ours(cal.store, cell, metric), f.task)
                    total += LOSSES[cal.cal.get("loss", "square")](err) if err is not None else 0.0
                scores.append((total, i))
            per[metric] = r.readings[min(scores)[1]]
        against = [f"{m} (best under {_values(rd)})" for m, rd in per.items() if rd != joint]
        out.append(
            f"- **{f.name}**: joint best {_values(joint)}; "
            + (
                f"columns that another reading fits better: {'; '.join(against)}."
                if against
                else "every column is fitted best by the joint reading."
            )
            + "\n"
        )
    return out or ["No fit has a shared reading to conflict over.\n"]


def _values(point: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items())


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m analysis.calibrate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny grids, 2-3 runs, small budgets: a smoke test")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where calibration.md goes (default: analysis/report; with --quick: calibration-quick/)",
    )
    ap.add_argument(
        "--presets",
        type=Path,
        default=None,
        help="where the preset files go (default: the package's bqlmj/presets, which the calibrated "
        "defaults are read from; with --quick: calibration-quick/)",
    )
    ap.add_argument("--plan", type=Path, default=PLAN, help="the plan whose [calibration] section to run")
    execution_arguments(ap)
    ap.add_argument("--runs-scale", type=float, default=1.0, help="multiply the runs per grid point (default: 1)")
    args = ap.parse_args(argv)
    if args.workers < 1 or not (args.runs_scale > 0 and math.isfinite(args.runs_scale)):
        print("analysis.calibrate: error: --workers must be >= 1 and --runs-scale > 0 and finite", file=sys.stderr)
        return 2
    scratch = Path("calibration-quick")  # a smoke test never writes into the package or over a report
    args.out = args.out or (scratch if args.quick else Path("analysis/report"))
    args.presets = args.presets or (scratch if args.quick else PRESET_DIR)
    try:
        plan = load_plan(args.plan)
    except ValueError as e:
        print(f"analysis.calibrate: error: {e}", file=sys.stderr)
        return 2
    try:  # before the search: a folder that cannot be written fails now, not after 10 minutes
        for folder in (args.out, args.presets):
            check_writable(folder)
    except OSError as e:
        print(f"analysis.calibrate: error: {folder} cannot be written: {e.strerror or e}", file=sys.stderr)
        return 2
    cal_doc = plan.doc["calibration"]
    runs = (
        QUICK_POINT_RUNS if args.quick else {t: max(2, round(n * args.runs_scale)) for t, n in cal_doc["runs"].items()}
    )
    ctx = Context(
        quick=args.quick,
        workers=args.workers,
        out=args.out,
        seed=args.seed,
        executor=args.executor,
        ray_address=args.ray_address,
    )
    store = Store(ctx)
    t0 = time.perf_counter()
    cal = Calibration(ctx, store, runs, cal_doc)
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            cal.run_stage(1)
            cal.run_stage(2)
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        what, code = stop_reason(e)
        print(f"analysis.calibrate: {what}; nothing written", file=sys.stderr)
        return code
    presets = {
        "paper-calibrated": {
            "name": "paper-calibrated",
            "description": "fitted by analysis.calibrate on the "
            "baseline rows of Tables 1, 3, 5 (see analysis/report/calibration.md)",
            "tasks": cal.preset(),
        },
        "literal": {
            "name": "literal",
            "description": "paper-calibrated, but with what the paper writes where it "
            "writes it: the cart-pole integrated as Eqs. (13), (15) (explicit Euler), its temperatures "
            "fitted under that reading",
            "tasks": cal.preset({"integrator": "explicit"}),
        },
    }
    wall = time.perf_counter() - t0
    for name, doc in presets.items():
        atomic(args.presets / f"{name}.json", json.dumps(doc, indent=2) + "\n")
    atomic(args.out / "calibration.md", report(cal, {k: v["tasks"] for k, v in presets.items()}, wall, argv, plan))
    print(f"calibration: {args.out / 'calibration.md'}; presets in {args.presets} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
