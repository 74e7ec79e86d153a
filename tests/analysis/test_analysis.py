"""analysis/: the statistics on known answers, and --quick end to end."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from analysis.stats.exploratory import bootstrap_ci, compare


def test_verdicts_on_synthetic_samples():
    rng = np.random.default_rng(0)
    low, high = rng.normal(10, 1, 100), rng.normal(12, 1, 100)
    assert compare(low, high, "lower", paper_effect=-2.0)["verdict"] == "replicated"
    assert compare(high, low, "lower", paper_effect=-2.0)["verdict"] == "not replicated"  # the other way
    same_a, same_b = rng.normal(10, 1, 100), rng.normal(10, 1, 100)
    # No difference, and the paper's large effect is ruled out by the CI.
    assert compare(same_a, same_b, "lower", paper_effect=-2.0)["verdict"] == "not replicated"
    # No difference, but too few runs to rule out the paper's effect.
    assert compare(same_a[:3], same_b[:3], "lower", paper_effect=-0.5)["verdict"] == "inconclusive"
    r = compare(low, high, "lower")
    assert r["mean_diff"] == pytest.approx(low.mean() - high.mean())
    assert r["effect"] == pytest.approx(np.median(low[:, None] - high[None, :]))  # Hodges-Lehmann
    assert r["ci"][0] < r["effect"] < r["ci"][1] and r["mean_ci"][0] < r["mean_diff"] < r["mean_ci"][1]
    assert r["p"] < 1e-10
    assert compare(high, low, "higher")["verdict"] == "replicated"


def test_bootstrap_ci_covers_the_true_mean_at_its_level():
    rng = np.random.default_rng(1)
    covered = sum(lo <= 5.0 <= hi for lo, hi in (bootstrap_ci(rng.exponential(5.0, 60), seed=i) for i in range(200)))
    assert 0.88 <= covered / 200 <= 0.99  # nominal 0.95; percentile bootstrap on a skewed law undercovers a bit


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    p = subprocess.run(
        [sys.executable, "-m", "analysis.reproduce", "--quick", "--out", str(out), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    return out


@pytest.mark.slow
def test_quick_reproduction_has_every_table_row(quick):
    rows = {n: list(csv.DictReader(open(quick / "equations" / f"table{n}.csv"))) for n in range(1, 7)}
    six = ["q", "sarsa", "adaptive-q", "eql", "esl", "sa-q"]
    assert [r["method"] for r in rows[1]] == six and [r["method"] for r in rows[2]] == [f"bq-{m}" for m in six]
    assert [r["method"] for r in rows[3]] == six and [r["method"] for r in rows[4]] == [f"bq-{m}" for m in six]
    assert [r["method"] for r in rows[5]] == ["q", "sarsa", "sa-q"]
    assert [r["method"] for r in rows[6]] == ["bq-q", "bq-sarsa", "bq-sa-q"]
    assert float(rows[1][0]["LE_paper"]) == 35.767 and float(rows[6][1]["trials_paper"]) == 461.74
    for n, table in rows.items():
        for r in table:
            metric = "trials" if n >= 5 else "LE"
            assert float(r[f"{metric}_ci_low"]) <= float(r[f"{metric}_mean"]) <= float(r[f"{metric}_ci_high"])
    report = (quick / "REPRODUCTION.md").read_text()
    for n in range(1, 7):
        assert f"### Table {n}:" in report
    for part in (
        "### Fig. 5",
        "### Fig. 13",
        "### The paper's claims",
        "### Sensitivity",
        "### The cart-pole gap",
        "wall time",
    ):
        assert part in report
    # A smoke test, and it says so: at the top, and in place of every verdict.
    assert report.splitlines()[2].startswith("**Smoke test (`--quick`)")
    assert "| **smoke** |" in report and not any(
        f"| **{v}" in report for v in ("replicated", "not replicated", "inconclusive", "fitted")
    )


@pytest.mark.slow  # over 5 s (issue 34: the fast tier under 2 min)
def test_quick_reproduction_figures_and_claims(quick):
    for name in ("fig5.png", "fig13.png", "curves_cliffwalk.png", "curves_mountaincar.png", "curves_cartpole.png"):
        data = (quick / "equations" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    grid = list(csv.DictReader(open(quick / "equations" / "fig5.csv")))
    assert len(grid) == 25 and {float(r["alpha_b"]) for r in grid} == {0.1, 0.3, 0.5, 0.7, 0.9}
    claims = list(csv.DictReader(open(quick / "equations" / "claims.csv")))
    assert not [v for c in claims for v in c.values() if v.startswith(("[", "("))]  # one value per cell
    assert all(
        float(c["ci_lo"]) <= float(c["effect"]) <= float(c["ci_hi"]) for c in claims if c["ci_lo"] and c["effect"]
    )
    # groups 1 (3), 2 (2 x 6 + 3 steps from P), 3 (3 x 6), 4 (3), 5 (5) and BQQ's optimum path
    assert len(claims) == 3 + 2 * 6 + 3 + 3 * 6 + 3 + 5 + 1
    assert {c["verdict"] for c in claims} <= {
        "replicated",
        "not replicated",
        "inconclusive",
        "not testable here",
        "fitted",
    }
    # Under the fitted default preset, the claims between baseline rows only are marked, never "replicated".
    for c in claims:
        assert (c["verdict"] == "fitted") == (c["baseline_only"] == "True")
    gap = list(csv.DictReader(open(quick / "equations" / "cartpole_gap.csv")))
    assert {r["reading"] for r in gap} >= {
        "angle in degrees inside the equations (explicit Euler)",
        "constant T 1e-2",
        "semi-implicit Euler (MuJoCo's order)",
        "the preset's runs, 120,000 cumulative steps",
    }


@pytest.mark.slow
def test_reproduce_interrupt_and_resume(tmp_path):
    import signal
    import time

    out = tmp_path / "r"
    args = [
        sys.executable,
        "-m",
        "analysis.reproduce",
        "--quick",
        "--out",
        str(out),
        "--workers",
        "2",
        "--skip",
        "sensitivity",
        "gap",
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "runs.jsonl"
    t0 = time.time()
    while not (journal.exists() and len(journal.read_text().splitlines()) >= 20):
        assert proc.poll() is None and time.time() - t0 < 300
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 130
    kept = len(journal.read_text().splitlines())
    assert not (out / "REPRODUCTION.md").exists()
    p = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert f"resuming: {kept} finished runs" in p.stderr or f"resuming: {kept - 1} finished runs" in p.stderr
    assert (out / "REPRODUCTION.md").exists()


def test_a_cell_asked_for_with_more_runs_reuses_the_runs_it_has():
    from analysis.store import Context, Store

    class Counting:
        def __init__(self):
            self.ran = []

        def imap(self, jobs):
            for cfg, k, seed, curve, tag in jobs:
                self.ran.append(k)
                yield {"LE": float(k), "tag": tag}

    ctx = Context(quick=True)
    store = Store(ctx, executor=Counting())
    store.ensure([ctx.cell("cliffwalk", "q", runs=2)])
    store.ensure([ctx.cell("cliffwalk", "q", runs=5)])  # run k depends on seed and k alone
    assert store.executor.ran == [0, 1, 2, 3, 4]
    assert list(store.metric(ctx.cell("cliffwalk", "q", runs=5), "LE")) == [0, 1, 2, 3, 4]
    store.ensure([ctx.cell("cliffwalk", "q", runs=7), ctx.cell("cliffwalk", "q", runs=9)])  # one call, two counts
    assert store.executor.ran == list(range(9))  # runs 5 and 6 once (before: twice, as two cells' jobs)


def test_a_cells_names_change_neither_its_journal_line_nor_its_digest_key(tmp_path):
    """Cells and keys are NamedTuples: read back from a journal they have their names again, and
    what is written from them (the journal's JSON, digest.json's keys) is the plain tuples' text."""
    import json

    from analysis.confirm.report import digest
    from analysis.store import Cell, Context, Key, Store

    class One:
        def imap(self, jobs):
            for cfg, k, seed, curve, tag in jobs:
                yield {"LE": float(k), "tag": tag}

    ctx = Context(quick=True)
    cell = ctx.cell("cliffwalk", "q", runs=2)
    assert isinstance(cell, Cell) and cell.key == cell[:4] and cell.runs == 2
    Store(ctx, executor=One(), journal=tmp_path / "runs.jsonl").ensure([cell])
    line = json.loads((tmp_path / "runs.jsonl").read_text().splitlines()[0])
    assert line["cell"] == ["cliffwalk", "q", "equations", [list(kv) for kv in cell.overrides], 2]
    again = Store(ctx, journal=tmp_path / "runs.jsonl")
    assert again.load() == 2
    (kept, k), *_ = again.results
    assert isinstance(kept, Key) and (kept.task, kept.method, kept.physics) == ("cliffwalk", "q", "equations")
    assert list(digest(again)) == [repr(tuple(cell.key))]  # "('cliffwalk', ...", never "Key(task=..."
