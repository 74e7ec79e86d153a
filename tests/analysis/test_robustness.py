"""The variant study (analysis/robustness/, analysis/archive/plan-v3/robustness.toml): the Delta e rule on
synthetic paired runs at each verdict's boundary, its power against a simulation of the rule, the
allocator within its budget, the plan's checks, and the command line."""

import gzip
import os
import math
import subprocess
import sys

import numpy as np
import pytest

from analysis import robustness as rob
from analysis.store import Context, Key, Store
from analysis.stats.confirmatory import change_effect, change_power, change_se, change_verdict, runs_for_change, z_of
from tests import ROOT

M = 0.1  # the margin
OK = (0.2, 0.4)  # a base interval that shows an effect
BASE = (0.2, 0.4)


# --- the verdict, at each boundary -------------------------------------------------------------


@pytest.mark.parametrize(
    "base, changed, delta, verdict",
    [
        # reversed: Delta e < 0 shown, the base's effect shown, the variant's e < 0 shown
        (OK, (-0.3, -1e-9), (-0.6, -0.01), "reversed"),
        (OK, (-M, 0.0), (-0.6, -0.01), "vanished"),  # hi at 0: not below 0, and inside the margin
        (OK, (-0.3, 0.0), (-0.6, -0.01), "weakened"),  # neither below 0 nor inside the margin
        ((0.0, 0.4), (-0.3, -0.01), (-0.6, -0.01), "weakened"),  # the base's effect not shown: no reversal
        # vanished: the variant's e inside +-margin, not above 0
        (OK, (-M, M), (-0.4, -1e-9), "vanished"),
        (OK, (-M, M + 1e-9), (-0.4, -1e-9), "weakened"),
        (OK, (1e-9, M), (-0.4, -0.05), "weakened"),  # the variant still shows an effect: weakened
        (OK, (-M, M), (-0.4, 0.0), "inconclusive"),  # the change is not shown
        # unchanged: Delta e inside +-margin, even where a small change is shown
        (OK, (0.1, 0.5), (-M, M), "unchanged"),
        (OK, (0.1, 0.5), (-M, -0.01), "unchanged"),
        (OK, (0.1, 0.5), (-M - 1e-9, M), "inconclusive"),
        (OK, (0.1, 0.5), (-M - 1e-9, -1e-9), "weakened"),
        (OK, (0.1, 0.5), (1e-9, M + 1e-9), "strengthened"),
        (OK, (0.1, 0.5), (0.0, M + 1e-9), "inconclusive"),
        (OK, (math.nan, 0.5), (-0.01, 0.01), "inconclusive"),
    ],
)
def test_change_verdict_at_its_boundaries(base, changed, delta, verdict):
    assert change_verdict(base, changed, delta, M) == verdict


def _paired(rng, n, mean, sd, shared):
    """n runs of one arm whose noise is partly ``shared`` with the other physics' run k."""
    return mean + sd * shared[:n] + sd * 0.3 * rng.standard_normal(n)


@pytest.mark.parametrize(
    "a_base, a_changed, verdict",
    [(60.0, 60.0, "unchanged"), (60.0, 80.0, "weakened"), (60.0, 100.0, "vanished"), (60.0, 120.0, "reversed")],
)
def test_change_effect_on_synthetic_paired_runs(a_base, a_changed, verdict):
    """B's mean 100, best 0: e = 1 - mean A / 100, on the base 0.4; on the variant 0.4, 0.2, 0, -0.2."""
    rng = np.random.default_rng(1)
    n = 400
    sa, sb = rng.standard_normal(n), rng.standard_normal(n)  # run k's seed: shared by both physics
    a0, b0 = _paired(rng, n, a_base, 10.0, sa), _paired(rng, n, 100.0, 10.0, sb)
    a1, b1 = _paired(rng, n, a_changed, 10.0, sa), _paired(rng, n, 100.0, 10.0, sb)
    r = change_effect(a0, b0, a1, b1, 0.0, z_of(0.05, 6), M, n_boot=1000)
    assert r["verdict"] == verdict
    assert abs(r["e_base"] - (1 - np.mean(a0) / np.mean(b0))) < 1e-12
    assert abs(r["delta"] - (r["e_changed"] - r["e_base"])) < 1e-12


def test_the_pairing_narrows_the_interval_where_runs_share_their_seed():
    rng = np.random.default_rng(2)
    n = 300
    sa, sb = rng.standard_normal(n), rng.standard_normal(n)
    a0, b0 = _paired(rng, n, 60.0, 10.0, sa), _paired(rng, n, 100.0, 10.0, sb)
    a1, b1 = _paired(rng, n, 70.0, 10.0, sa), _paired(rng, n, 100.0, 10.0, sb)
    paired = change_effect(a0, b0, a1, b1, 0.0, 2.5, M)["sd"]
    shuffled = change_effect(a0, b0, rng.permutation(a1), rng.permutation(b1), 0.0, 2.5, M)["sd"]
    assert paired < 0.5 * shuffled


def test_a_variant_with_fewer_runs_pairs_its_first_runs_and_the_base_keeps_all():
    rng = np.random.default_rng(3)
    a0, b0 = rng.normal(60, 10, 200), rng.normal(100, 10, 200)
    a1, b1 = a0[:50] + 1.0, b0[:50]
    r = change_effect(a0, b0, a1, b1, 0.0, 2.5, M)
    assert r["n"] == (200, 200, 50, 50)
    assert abs(r["e_base"] - (1 - a0.mean() / b0.mean())) < 1e-12  # all 200 base runs
    assert abs(r["e_changed"] - (1 - a1.mean() / b1.mean())) < 1e-12


def test_a_variant_whose_arms_sit_at_the_bound_is_not_testable():
    a0, b0 = np.r_[np.full(10, 1.0), 2.0], np.full(11, 3.0)
    r = change_effect(a0, b0, np.zeros(11), np.zeros(11), 0.0, 2.5, M)
    assert r["verdict"] == "not testable here"


# --- power ---------------------------------------------------------------------------------------


def test_power_by_the_rule_matches_a_simulation_of_the_rule():
    """One cell shape: arms normal with sd 30 (A) and 25 (B) about B's gap 100, the base effect 0.1
    at 200 runs, a variant at 150 runs where it vanished (e 0). The rule's power at the design's sd
    (``change_power`` of ``change_se``) against the share of simulated experiments whose interval of
    Delta e, by the rule's own bootstrap, excludes 0 below."""
    n0, n1, z = 200, 150, z_of(0.05, 3)
    sd_a, sd_b, e0 = 30.0, 25.0, 0.1
    predicted = change_power(e0, change_se(sd_a, sd_b, 100.0, e0, n1, n0), z)
    rng = np.random.default_rng(7)
    sims, hits = 300, 0
    for i in range(sims):
        a0, b0 = rng.normal(90, sd_a, n0), rng.normal(100, sd_b, n0)
        a1, b1 = rng.normal(100, sd_a, n1), rng.normal(100, sd_b, n1)
        r = change_effect(a0, b0, a1, b1, 0.0, z, M, n_boot=300, seed=i)
        hits += r["ci"][1] < 0
    assert 0.3 < predicted < 0.9  # a shape where power is neither 0 nor 1
    assert abs(hits / sims - predicted) < 0.08, (hits / sims, predicted)


def test_runs_for_change_reach_the_target_and_no_fewer_do():
    args = (0.3, 30.0, 25.0, 100.0)
    z = z_of(0.05, 3)
    n = runs_for_change(*args, 200, z, 0.8)
    assert change_power(0.3, change_se(*args[1:], 0.3, int(n), 200), z) >= 0.8
    assert change_power(0.3, change_se(*args[1:], 0.3, int(n) - 1, 200), z) < 0.8
    assert runs_for_change(0.05, 30.0, 25.0, 100.0, 50, z, 0.8) == math.inf  # the base alone is too wide


# --- the allocator ---------------------------------------------------------------------------


def _cell(i, variant, need, cost, arms=None, n_max=600):
    return {
        "id": f"c{i}",
        "variant": variant,
        "arms": arms or (f"a{i}", f"b{i}"),
        "cost": (cost, cost),
        "need": need,
        "n_max": n_max,
        "n_base": n_max,
        "sd_a": 30.0,
        "sd_b": 25.0,
        "gap_b": 100.0,
        "e_base": 0.2,
        "z": 2.4,
        "power": 0.8,
    }


def test_the_allocator_honours_its_budget_and_states_the_mde_of_every_cell_it_cuts():
    cells = [_cell(0, "v", 200, 0.1), _cell(1, "v", 300, 2.0), _cell(2, "w", 400, 2.0), _cell(3, "w", math.inf, 1.0)]
    budget = 2 * 200 * 0.1 + 2 * 300 * 2.0 + 500.0  # the first two fit whole; 500 s are left for the rest
    out = rob.allocate(cells, budget)
    assert out["fits"] and out["cpu_seconds"] <= budget
    got = {c["id"]: c for c in out["cells"]}
    assert got["c0"]["runs"] == 200 and got["c1"]["runs"] == 300 and not got["c0"]["limit"]
    spent = sum(2 * got[c["id"]]["runs"] * c["cost"][0] for c in cells)
    assert abs(spent - out["cpu_seconds"]) < 1e-9
    for cid in ("c2", "c3"):
        assert got[cid]["limit"] == "budget" and 3 <= got[cid]["runs"] < 400
        assert math.isfinite(got[cid]["mde"]) and got[cid]["mde"] > 0
    assert got["c2"]["runs"] == got["c3"]["runs"]  # the cut cells share one cap


def test_the_allocator_counts_shared_arms_once():
    shared = ("a", "b")
    cells = [_cell(0, "v", 300, 1.0, shared), _cell(1, "v", 200, 1.0, shared)]
    out = rob.allocate(cells, 600.0)  # 300 runs of the two shared arms: both cells whole
    assert [c["runs"] for c in out["cells"]] == [300, 300] and out["cpu_seconds"] == 600.0


# --- the plan ------------------------------------------------------------------------------------


def test_the_committed_study_names_plan_v3s_claims_and_the_issues_variants():
    s = rob.load()
    assert s.base_plan.sha256 == (s.base_dir / "plan.sha256").read_text().strip()
    assert s.base_dir == ROOT / "analysis/archive/plan-v3/report/mujoco-native"  # archived with plan v3
    ids = {c.id for c in s.claims}
    assert {"t6-bq-q-trials", "t6-bq-sarsa-trials", "t6-bq-sa-q-trials"} <= ids
    assert {f"t4-bq-{m}-{x}" for m in ("q", "sarsa", "sa-q") for x in ("LE", "TLE")} <= ids
    assert {"friction", "rk4", "force-noise-2"} <= set(s.variants["cartpole"])
    assert any(v.startswith(("pole-", "cart-")) for v in s.variants["cartpole"])
    assert {v.split("-")[0] for v in s.variants["mountaincar"]} == {"rolling", "car"}
    assert s.test["budget_wall_hours"] <= 3.0


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace('"t4-bq-q-LE",', '"t4-nope",', 1), "is not a shift claim"),
        (lambda t: t.replace('"rk4"', '"rk5"'), "has no variant 'rk5'"),
        (lambda t: t.replace("power = 0.8 ", "power = 1.8 "), "[test] power"),
        (lambda t: t.replace('base_plan_sha256 = "a', 'base_plan_sha256 = "b'), "is not the plan of sha256"),
        (lambda t: t + "\n[runs.t6-bq-q-trials]\nfriction = 100000\n", "runs must be in 3.."),
        (lambda t: "title = [", "not valid TOML"),
    ],
)
def test_a_bad_study_plan_is_a_one_line_error(tmp_path, edit, message):
    text = rob.PLAN.read_text()
    if "[runs]" in text:
        text = text[: text.index("[runs]")]
    bad = tmp_path / "robustness.toml"
    bad.write_text(edit(text))
    (tmp_path / "plan.toml").write_bytes((rob.PLAN.parent / "plan.toml").read_bytes())  # its base plan, v3
    with pytest.raises(ValueError, match=None) as e:
        rob.load(bad)
    assert message in str(e.value) and "\n" not in str(e.value)
    p = subprocess.run(
        [sys.executable, "-m", "analysis.robustness", "--plan", str(bad), "--quick", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert p.returncode == 2 and len(p.stderr.splitlines()) == 1 and message in p.stderr
    assert not (tmp_path / "o").exists()


# --- borrowed runs ------------------------------------------------------------------------------


def test_borrowed_runs_are_read_but_never_written_into_the_borrowers_journal(tmp_path):
    ctx = Context(quick=True)
    other = Store(ctx)
    other.results[Key("cliffwalk", "q", "equations", ()), 0] = {"LE": 1.0}
    mine = Store(ctx, journal=tmp_path / "runs.jsonl", compact=True)
    mine.results[Key("cliffwalk", "sarsa", "equations", ()), 0] = {"LE": 2.0}
    assert mine.borrow(other) == 1 and len(mine.results) == 2
    mine.write_compact()
    text = gzip.decompress((tmp_path / "runs.jsonl.gz").read_bytes()).decode()
    assert '"sarsa"' in text and '"q"' not in text


def test_a_cell_reads_the_runs_its_shared_arms_get_for_another_cell():
    shared = ("a", "b")
    cells = [_cell(0, "v", 100, 1.0, shared), _cell(1, "v", 400, 1.0, shared)]
    out = rob.allocate(cells, 800.0)
    assert [c["runs"] for c in out["cells"]] == [400, 400] and out["cpu_seconds"] == 800.0


@pytest.mark.slow
def test_a_study_killed_by_sigkill_resumes_to_the_same_table_and_keeps_the_cut_part_on_record(tmp_path):
    """kill -9 mid-run: the working journal keeps the finished runs, session.json the part that was
    cut (it is written when a part starts), and --resume gives the table of an uninterrupted run."""
    import csv
    import json
    import signal
    import time

    whole, cut = tmp_path / "whole", tmp_path / "cut"

    def cmd(out, *extra):
        return [sys.executable, "-m", "analysis.robustness", "--quick", "--out", str(out), "--workers", "2", *extra]

    assert subprocess.run(cmd(whole), cwd=ROOT, capture_output=True, timeout=900).returncode == 0
    p = subprocess.Popen(
        cmd(cut), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    journal = cut / "runs.jsonl"
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and not (journal.exists() and len(journal.read_text().splitlines()) >= 8):
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=60)
    parts = json.loads((cut / "session.json").read_text())["parts"]
    assert [x["ended"] for x in parts] == ["running (cut)"]
    r = subprocess.run(cmd(cut, "--resume"), cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-1500:]
    parts = json.loads((cut / "session.json").read_text())["parts"]
    assert [x["ended"] for x in parts] == ["running (cut)", "finished"]

    def table(folder):
        with open(folder / "robustness.csv") as f:
            return [{k: v for k, v in row.items() if k != "seconds_per_run"} for row in csv.DictReader(f)]

    assert table(cut) == table(whole)


def test_the_committed_report_states_each_cells_limit_and_the_margins_caveat():
    """robustness.md names, per cell, the budget's cut (from design.json) and a base effect inside the
    margin, and says what its rule cannot tell; its rows are the committed csv's."""
    import json

    text = (rob.OUT / "robustness.md").read_text()
    design = {(c["id"], c["variant"]): c for c in json.loads((rob.OUT / "design.json").read_text())["cells"]}
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| t") and line.count(" | ") == 9]
    assert len(rows) == len(design) == 24
    for r in rows:
        cell, limit = design[(r[0][2:], r[1])], r[-1]
        assert ("budget: " in limit) == (cell["limit"] == "budget"), (r[0], limit)
        assert ("no count reaches the power" in limit) == (cell["limit"] == "base"), (r[0], limit)
    assert "## What this rule cannot tell" in text and "7 of the unchanged intervals hold the whole loss" in text


def _top(t: str, line: str) -> str:
    """A key added at the top level of a study's TOML (before its first table)."""
    return t.replace('physics = "mujoco-native"', f'physics = "mujoco-native"\n{line}', 1)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace('physics = "mujoco-native"', "", 1), "physics is missing"),
        (lambda t: t.replace('physics = "mujoco-native"', 'physics = "bullet"', 1), "physics must be mujoco or"),
        (lambda t: t.replace('physics = "mujoco-native"', 'physics = "equations"', 1), "physics must be mujoco or"),
        (lambda t: _top(t.replace("[variants]", "[old_variants]"), 'variants = ["rk4"]'), "variants must be a table"),
        (lambda t: t.replace("mountaincar = [", "mountaincar = 3 #[", 1), "[variants] must map each task to an array"),
        (lambda t: _top(t.replace("[test]", "[old_test]"), "test = 3"), "test must be a table"),
        (lambda t: t.replace("n_boot = 2000", "n_boot = 2000.5", 1), "[test] n_boot must be a whole number"),
        (lambda t: t.replace("power = 0.8 ", "power = 0 ", 1), "[test] power must be a number in (0, 1), got 0"),
    ],
)
def test_a_study_plans_values_are_checked_before_any_run(tmp_path, edit, message):
    """robustness.toml's physics, variants, [test] and their types and ranges: each a one-line
    ValueError naming the value (they were tracebacks, and power = 0 was taken)."""
    bad = tmp_path / "robustness.toml"
    bad.write_text(edit(rob.PLAN.read_text()))
    (tmp_path / "plan.toml").write_bytes((rob.PLAN.parent / "plan.toml").read_bytes())
    with pytest.raises(ValueError) as e:
        rob.load(bad)
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)
