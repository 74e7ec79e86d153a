"""The paper's Figs. 6-11: the path each cliff-walk method learns from the test start P.

For Q-learning, Sarsa, ESL (Figs. 6-8) and BQQ, BQSA, BQESL (Figs. 9-11, at the alpha_b of
Example 1's text: 0.9, 0.9, 0.3) this runs runs 0..N-1 of the confirmatory plan's cells (its
seed, the default preset) and keeps, of each run, the test episode from P exactly as the
protocol's test phase ran it (a traced episode of that phase, not a second greedy walk). The
paper draws one path per method and averages the steps over 100 runs; the paper does not say
which run it drew, so this draws the path most runs take (the first run that takes it, with
its greedy action in every cell) and says its share of the runs.

Every run that the committed confirmatory journal (``analysis/report/runs.jsonl.gz``) also
holds must give its P_steps there, or the tool stops: the figures are of those runs.

Writes ``paths.csv`` (one row per run: method, run, P_steps, the path's cells), ``figures.csv``
(one row per figure) and ``cliff-paths.png`` into --out (default analysis/report/cliff-paths;
``--quick``: 4 runs into a scratch folder).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from analysis.store import Context, Store, key
from analysis.common import save_png, shown, write_csv
from analysis.plan import load as load_plan
from bqlmj.config import default_config
from bqlmj.learner import run as run_one
from bqlmj.tasks import cliffwalk as cw

REPORT = Path(__file__).parent / "report"
OUT = REPORT / "cliff-paths"
JOURNAL = REPORT / "runs.jsonl"  # the confirmatory run of the plan, on the equations
P_INDEX = cw.START_CELLS.index(cw.BOTTOM_LEFT)  # the test episode that starts at P
NAMES = {"q": "Q-learning", "sarsa": "Sarsa", "esl": "ESL", "bq-q": "BQQ", "bq-sarsa": "BQSA", "bq-esl": "BQESL"}


def figures(plan) -> list[dict]:
    """Figs. 6-11 in the paper's order: the base methods of the plan's three P_steps claims of
    Table 2, then the backward ones at the claim's alpha_b, each with the paper's mean steps."""
    ps = {c.a: c for c in plan.claims if c.table == 2 and c.metric == "P_steps"}
    order = ("q", "sarsa", "esl")
    rows = [dict(method=c.b, over={}, paper=c.paper_b) for b in order for c in ps.values() if c.b == b]
    rows += [dict(method=c.a, over=dict(c.a_over), paper=c.paper_a) for b in order for c in ps.values() if c.b == b]
    return [dict(figure=6 + i, **r) for i, r in enumerate(rows)]


class PathFromP:
    """A recorder of one episode: the test episode from P. Its trace holds the state before each
    step, so the path is its cells and, for an arrival, the goal."""

    def __init__(self):
        self.path: list[int] | None = None
        self.Q: np.ndarray | None = None

    def wants(self, kind, n):
        return [P_INDEX] if kind == "test" else []

    def rows(self, max_steps):
        return max_steps

    def episode(self, kind, episode, trace, learner, first_step=0):
        self.path = [int(c) for c in trace[:, 0]]

    def phase(self, kind, phase, learner):
        if kind == "test":
            if bool(phase.terminated[P_INDEX]):
                self.path.append(cw.GOAL)
            self.Q = learner.Q.copy()


def run_paths(fig: dict, runs: range, seed: int) -> list[dict]:
    """Each run's P_steps, its path from P and its final Q-table (the figure's arrows)."""
    cfg = default_config("cliffwalk", fig["method"], **fig["over"])
    out = []
    for k in runs:
        rec = PathFromP()
        row = run_one(cfg, k, seed, recorder=rec)
        out.append(dict(run=k, P_steps=int(row["P_steps"]), path=rec.path, Q=rec.Q))
    return out


def check_journal(fig: dict, rows: list[dict], store: Store, ctx: Context) -> int:
    """Every run the confirmatory journal holds must have its P_steps there; returns how many it holds."""
    cell = ctx.cell("cliffwalk", fig["method"], **fig["over"])
    checked = 0
    for r in rows:
        kept = store.results.get(key(cell, r["run"]))
        if kept is not None:
            if int(kept["P_steps"]) != r["P_steps"]:
                raise ValueError(
                    f"{fig['method']} run {r['run']}: P_steps {r['P_steps']}, the confirmatory journal has "
                    f"{kept['P_steps']}: these are not the committed runs"
                )
            checked += 1
    return checked


def summary(fig: dict, rows: list[dict]) -> dict:
    paths = Counter(tuple(r["path"]) for r in rows)
    path, n = paths.most_common(1)[0]
    drawn = next(r["run"] for r in rows if tuple(r["path"]) == path)
    steps = np.array([r["P_steps"] for r in rows], dtype=float)
    return dict(
        figure=fig["figure"],
        method=fig["method"],
        alpha_b=fig["over"].get("alpha_b", ""),
        runs=len(rows),
        mean_P_steps=round(float(steps.mean()), 4),
        paper_P_steps=fig["paper"],
        optimal_share=round(float((steps == cw.shortest_path_length(cw.BOTTOM_LEFT)).mean()), 4),
        paths=len(paths),
        drawn_run=drawn,
        drawn_share=round(n / len(rows), 4),
        drawn_steps=len(path) - 1 if path[-1] == cw.GOAL else len(path),
        drawn_path=" ".join(map(str, path)),
    )


def arrival(s: dict) -> str:
    """The drawn path's length, or that it never reaches the goal."""
    if s["drawn_path"].split()[-1] == str(cw.GOAL):
        return f"{s['drawn_steps']} steps"
    return f"no arrival in {s['drawn_steps']} steps"


def visit_shares(rows: list[dict]) -> np.ndarray:
    """Per cell, the share of runs whose path from P passes through it."""
    share = np.zeros(cw.N_CELLS)
    for r in rows:
        share[list(set(r["path"]))] += 1
    return share / len(rows)


def draw(summaries: list[dict], tables: dict, visited: dict, path: Path) -> None:
    """Six panels, as Figs. 6-11: the grid (cliff red, goal green, P; a cell the darker blue the
    more runs' paths pass through it), the drawn run's greedy action in every cell and its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(2, 3, figsize=(12, 5.4))
    for ax, s in zip(axes.flat, summaries):
        visits = visited[s["method"]]
        for c in range(cw.N_CELLS):
            x, y = c % cw.N_COLS, c // cw.N_COLS
            shade = plt.cm.Blues(0.05 + 0.45 * visits[c])
            color = {**dict.fromkeys(cw.CLIFF, "#c82828"), cw.GOAL: "#28a03c"}.get(c, shade)
            ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, facecolor=color, edgecolor="white"))
        cells = np.array(cw.START_CELLS)
        arrows = cw.ARROWS[tables[s["method"]].argmax(axis=1)[cells]]
        ax.quiver(cells % cw.N_COLS - 0.25 * arrows[:, 0], cells // cw.N_COLS - 0.25 * arrows[:, 1],
                  arrows[:, 0], arrows[:, 1], color="#888888", angles="xy", scale_units="xy", scale=2.2,
                  width=0.006, zorder=3)  # fmt: skip
        p = np.array([int(c) for c in s["drawn_path"].split()])
        ax.plot(p % cw.N_COLS, p // cw.N_COLS, color="#1f4fbf", lw=3, alpha=0.6, marker="o", ms=4, zorder=2)
        for cell, label in ((cw.BOTTOM_LEFT, "P"), (cw.GOAL, "G")):
            x, y = cell % cw.N_COLS, cell // cw.N_COLS
            ax.text(x - 0.42, y - 0.38, label, ha="left", va="top", fontsize=8, weight="bold", zorder=4)
        ax.set_xlim(-0.5, cw.N_COLS - 0.5)
        ax.set_ylim(cw.N_ROWS - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        over = f", alpha_b {s['alpha_b']}" if s["alpha_b"] != "" else ""
        ax.set_title(
            f"Fig. {s['figure']}: {NAMES[s['method']]}{over}\n"
            f"{s['drawn_share']:.0%} of {s['runs']} runs take this path ({arrival(s)}; run {s['drawn_run']})\n"
            f"from P: {s['mean_P_steps']:.2f} steps on average (paper {s['paper_P_steps']})",
            fontsize=8.5,
        )
    fig.text(0.5, 0.005, "blue: the share of runs whose path from P passes through a cell; arrows: the drawn "
             "run's greedy action; line: its path", ha="center", fontsize=8)  # fmt: skip
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    save_png(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.cliff_paths", description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=100, help="runs per method (default: the paper's %(default)s)")
    ap.add_argument("--out", type=Path, default=None, help=f"the report's folder (default: {shown(OUT)})")
    ap.add_argument("--quick", action="store_true", help="4 runs per method into a scratch folder (for tests)")
    args = ap.parse_args(argv)
    runs = 4 if args.quick else args.runs
    if not 1 <= runs <= 100_000:
        print(f"analysis.cliff_paths: error: --runs must be in 1..100000, got {runs}", file=sys.stderr)
        return 2
    out = args.out or (Path(tempfile.mkdtemp(prefix="cliff-paths-")) if args.quick else OUT)
    if out.exists() and not out.is_dir():
        print(f"analysis.cliff_paths: error: --out {out} is a file, not a folder", file=sys.stderr)
        return 2
    plan = load_plan()
    ctx = Context(seed=plan.seed)
    try:
        store = Store.read_only(ctx, JOURNAL.parent)
    except ValueError as e:
        print(f"analysis.cliff_paths: error: {e}", file=sys.stderr)
        return 2
    per_run, summaries, tables, visited = [], [], {}, {}
    for fig in figures(plan):
        rows = run_paths(fig, range(runs), plan.seed)
        try:
            checked = check_journal(fig, rows, store, ctx)
        except ValueError as e:
            print(f"analysis.cliff_paths: error: {e}", file=sys.stderr)
            return 1
        s = {**summary(fig, rows), "journal_runs": checked}
        summaries.append(s)
        visited[fig["method"]] = visit_shares(rows)
        tables[fig["method"]] = rows[[r["run"] for r in rows].index(s["drawn_run"])]["Q"]
        per_run += [
            dict(method=fig["method"], alpha_b=s["alpha_b"], run=r["run"], P_steps=r["P_steps"],
                 path=" ".join(map(str, r["path"])))
            for r in rows
        ]  # fmt: skip
    try:
        write_csv(out / "paths.csv", per_run)
        write_csv(out / "figures.csv", summaries)
        draw(summaries, tables, visited, out / "cliff-paths.png")
    except OSError as e:
        print(f"analysis.cliff_paths: error: {e.filename or out}: {e.strerror or e}", file=sys.stderr)
        return 1
    print(f"Figs. 6-11: {shown(out / 'cliff-paths.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
