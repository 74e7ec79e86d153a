"""analysis.cliff_paths: the paper's Figs. 6-11 from the test phase's own episode from P."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from analysis import cliff_paths as cp
from analysis.store import Context, Store, key
from analysis.plan import load as load_plan
from bqlmj.tasks import cliffwalk as cw
from tests import ROOT

COMMITTED = ROOT / "analysis" / "report" / "cliff-paths"


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def greedy_walk(Q, max_steps=40):
    """The greedy walk from P on the Gymnasium env, argmax with ties to the lowest action: cells
    visited, the goal included on arrival."""
    env = cw.CliffWalkEnv()
    cell, _ = env.reset(options={"state": cw.BOTTOM_LEFT})
    path = [cell]
    for _ in range(max_steps):
        cell, _, terminated, _, _ = env.step(int(np.argmax(Q[cell])))
        path.append(cell)
        if terminated:
            return path
    return path[:-1]  # the cut episode: its cells before each step


@pytest.mark.parametrize("method", ["sarsa", "esl"])
def test_the_path_is_the_greedy_walk_on_the_runs_own_table(method):
    """The recorder's path equals a walk by the Gymnasium env on the run's final Q-table, on runs
    that arrive and on runs that do not (ESL's runs that stay at P)."""
    fig = next(f for f in cp.figures(load_plan()) if f["method"] == method)
    rows = cp.run_paths(fig, range(8), seed=0)
    for r in rows:
        assert r["path"] == greedy_walk(r["Q"])
        arrived = r["path"][-1] == cw.GOAL
        assert r["P_steps"] == (len(r["path"]) - 1 if arrived else 40)
    assert len({tuple(r["path"]) for r in rows}) > 1  # the runs differ: a test of something


def test_figures_are_the_papers_six_at_the_texts_alpha_b():
    figs = cp.figures(load_plan())
    assert [(f["figure"], f["method"], f["over"].get("alpha_b")) for f in figs] == [
        (6, "q", None), (7, "sarsa", None), (8, "esl", None),
        (9, "bq-q", 0.9), (10, "bq-sarsa", 0.9), (11, "bq-esl", 0.3),
    ]  # fmt: skip
    assert [f["paper"] for f in figs] == [13.74, 15.8, 13.8, 13.0, 13.02, 13.4]  # Example 1's text


def test_committed_figures_csv_is_the_summary_of_committed_paths():
    """Each figure's row (its mean, share, drawn run and path) recomputed from paths.csv."""
    runs = read(COMMITTED / "paths.csv")
    for fig, row in zip(cp.figures(load_plan()), read(COMMITTED / "figures.csv"), strict=True):
        mine = [
            dict(run=int(r["run"]), P_steps=int(r["P_steps"]), path=[int(c) for c in r["path"].split()])
            for r in runs
            if r["method"] == fig["method"]
        ]
        assert len(mine) == 100
        assert {k: str(v) for k, v in cp.summary(fig, mine).items()} == {k: row[k] for k in row if k != "journal_runs"}


def test_committed_paths_are_the_confirmatory_runs():
    """Every committed run's P_steps equals the confirmatory journal's, where it holds that run."""
    plan = load_plan()
    ctx = Context(seed=plan.seed)
    store = Store.read_only(ctx, cp.JOURNAL.parent)
    runs = read(COMMITTED / "paths.csv")
    checked = 0
    for fig in cp.figures(plan):
        cell = ctx.cell("cliffwalk", fig["method"], **fig["over"])
        for r in (r for r in runs if r["method"] == fig["method"]):
            kept = store.results.get(key(cell, int(r["run"])))
            if kept is not None:
                assert int(kept["P_steps"]) == int(r["P_steps"])
                checked += 1
    assert checked == sum(int(r["journal_runs"]) for r in read(COMMITTED / "figures.csv")) >= 500


def test_the_docs_table_is_figures_csv():
    """docs/reproduction.md's table of Figs. 6-11, row for row from the committed figures.csv."""
    text = (ROOT / "docs" / "reproduction.md").read_text()
    table = [line for line in text.split("## The paper's Figs. 6-11")[1].splitlines() if line.startswith("| ")][1:]
    rows = read(COMMITTED / "figures.csv")
    assert len(table) == len(rows) == 6
    for line, r in zip(table, rows):
        fig, _, mean, paper, optimal, paths = [c.strip() for c in line.strip("|").split("|")]
        assert (fig, mean, paths) == (r["figure"], f"{float(r['mean_P_steps']):.2f}", r["paths"])
        assert float(paper) == float(r["paper_P_steps"]) and optimal == f"{float(r['optimal_share']):.0%}"
    journal = sum(int(r["journal_runs"]) for r in rows)
    assert f"({journal} of the 600)" in text


def test_a_run_unlike_the_journals_stops_the_tool():
    plan = load_plan()
    ctx = Context(seed=plan.seed)
    fig = cp.figures(plan)[0]
    store = Store(ctx)
    store.results[key(ctx.cell("cliffwalk", "q"), 0)] = {"P_steps": 14}
    with pytest.raises(ValueError, match="not the committed runs"):
        cp.check_journal(fig, [dict(run=0, P_steps=13, path=[])], store, ctx)


def test_quick_writes_scratch_only_and_equals_the_committed_runs(tmp_path):
    out = tmp_path / "paths"
    p = subprocess.run(
        [sys.executable, "-m", "analysis.cliff_paths", "--quick", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["cliff-paths.png", "figures.csv", "paths.csv"]
    assert (out / "cliff-paths.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    committed = {(r["method"], r["run"]): r for r in read(COMMITTED / "paths.csv")}
    quick = read(out / "paths.csv")
    assert len(quick) == 6 * 4 and all(committed[(r["method"], r["run"])] == r for r in quick)


@pytest.mark.parametrize(
    "args, message", [(["--runs", "0"], "--runs must be in 1..100000"), (["--out", "FILE"], "is a file, not a folder")]
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    (tmp_path / "FILE").write_text("x")
    args = [str(tmp_path / "FILE") if a == "FILE" else a for a in args]
    p = subprocess.run(
        [sys.executable, "-m", "analysis.cliff_paths", *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 2 and message in p.stderr and len(p.stderr.strip().splitlines()) == 1
