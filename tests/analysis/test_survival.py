"""The survival campaign (analysis/survival/, analysis/survival.toml): the plan's checks, the
sequential looks (a decided row draws no more runs), the cost model, the design's run counts against
the rule's simulated power, and the command line."""

import math
import subprocess
import sys

import numpy as np
import pytest

from analysis import survival as sv
from analysis.store import Store
from analysis.stats.confirmatory import look_runs
from tests import ROOT


@pytest.fixture(scope="module")
def plan():
    return sv.load()


def test_the_committed_plan_holds_the_issues_rows_in_their_order(plan):
    """The four cart-pole physics rows, then the 12 cart-pole variant cells (RK4 and friction
    first), then the mountain car's 12; families of 4, 3 and 6 claims."""
    rows = plan.rows
    assert [r.claim.id for r in rows[:4]] == list(plan.doc["physics_rows"]) and all(r.physics_row for r in rows[:4])
    cart = [r for r in rows[4:] if r.claim.task == "cartpole"]
    assert len(cart) == 12 and [r.change for r in cart[:6]] == ["rk4"] * 3 + ["friction"] * 3
    assert sum(r.claim.task == "mountaincar" for r in rows) == 12
    assert {plan.m(r.family) for r in rows} == {4, 3, 6}
    assert rows[0].side(False) == ("equations", "") and rows[0].side(True) == ("mujoco-native", "")
    assert cart[0].side(False) == ("mujoco-native", "") and cart[0].side(True) == ("mujoco-native", "rk4")


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda t: t.replace('"rk4", "friction"', '"rk5", "friction"'), "has no variant 'rk5'"),
        (
            lambda t: t.replace('"t6-bq-q-trials", "t6-bq-sarsa-trials", "t6-bq-sa-q-trials", "t6-b', '"t2-x", "t6-b'),
            "'t2-x'",
        ),
        (lambda t: t.replace("looks = 4 ", "looks = 0 "), "[test] looks"),
        (lambda t: t.replace("power = 0.8 ", "power = 0 "), "[test] power"),
        (lambda t: t.replace('base_plan_sha256 = "3', 'base_plan_sha256 = "4'), "is not the plan of sha256"),
        (lambda t: t.replace('"rk4" = 1500, "friction"', '"rk4" = 2, "friction"'), "runs must be in 3..1500"),
        (
            lambda t: t.replace('t4-bq-q-LE = { "rolling-0.003"', 't4-bq-q-LE = { "obs-noise"'),
            "is not one of the plan's rows",
        ),
        (lambda t: t.replace("[variants]", "[variantz]"), "variants must be a dict"),
    ],
)
def test_a_bad_plan_is_a_one_line_error_with_exit_2(tmp_path, edit, message):
    text = edit(sv.PLAN.read_text())
    (tmp_path / "plan.toml").write_bytes((sv.HERE / "plan.toml").read_bytes())
    (tmp_path / "survival.toml").write_text(text)
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("(", r"\(")):
        sv.load(tmp_path / "survival.toml")
    p = subprocess.run(
        [sys.executable, "-m", "analysis.survival", "--plan", str(tmp_path / "survival.toml"), "--quick"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


def _fill(store, cell, values):
    for k, v in enumerate(values):
        store.results[cell.key, k] = {"trials": float(v), "seed": store.ctx.seed}


def test_a_row_decided_at_a_look_draws_no_more_runs_and_an_open_one_goes_on(plan, monkeypatch):
    """Two rows on synthetic runs already in the store: the physics row keeps its effect exactly on
    every run (unchanged at look 1); the variant cell, whose base is that row's changed side, has
    changed runs too noisy to tell (inconclusive at every look): the first closes at look 1 with
    its first look's runs, the second runs to the last look."""
    rows = [plan.rows[0], plan.rows[4]]  # a physics row and the first cart-pole variant cell
    from analysis.survival import decide

    monkeypatch.setattr(decide, "selected", lambda s, quick: rows)  # run_looks reads it there
    runs = {r.id: 800 for r in plan.rows}
    s = sv.Survival(plan.path, plan.sha256, plan.doc, plan.base, plan.rows, runs)
    ctxs = sv.contexts(s)
    store = Store(ctxs["mujoco-native"])
    rng = np.random.default_rng(0)
    kept = (400 + 20 * rng.standard_normal(800), 600 + 20 * rng.standard_normal(800))
    for changed in (False, True):  # row 0: the same runs on both sides, a large effect
        for cell, x in zip(sv.arms(ctxs, rows[0], changed, 800), kept):
            _fill(store, cell, x)
    for cell, mean in zip(sv.arms(ctxs, rows[1], True, 800), (400, 600)):  # row 1's variant: very noisy
        _fill(store, cell, mean + 3000 * rng.standard_normal(800))
    asked = []
    store.ensure = lambda cells, label="": asked.append([c[4] for c in cells])
    out = sv.run_looks(s, ctxs, store, quick=False)
    first = look_runs(800, plan.test["looks"])[0]
    assert out[0]["verdict"] == "unchanged" and out[0]["look"] == 1 and min(out[0]["n"]) == first
    assert out[1]["look"] == plan.test["looks"] and out[1]["verdict"] == "inconclusive"
    assert asked[0] == [first] * 8 and all(n > first for n in asked[-1]) and len(asked[-1]) == 4


def test_the_cost_per_run_is_cpu_per_step_times_the_bases_steps_and_the_paired_ratio():
    """Pilot: the variant's runs take 3 and 5 CPU-s for 1000 and 3000 steps (1 ms a step: 4000
    steps in 8 s... 2 ms per step), the base's paired runs 1000 and 1000 steps: twice the steps.
    The base's journal averages 1500 steps a run: 2e-3 s x 1500 x 2 = 6 s."""
    pilots = {"v": [(3.0, 1000), (5.0, 3000)], "b": [(0.5, 1000), (0.5, 1000)]}
    assert sv.cost_per_run("v", "b", pilots, 1500.0) == pytest.approx(8.0 / 4000 * 1500 * 2.0)
    assert sv.cost_per_run("v", "b", {"v": [(3.0, None)], "b": [(1.0, None)]}, None) == 3.0  # no steps counted


def test_the_designs_powers_are_the_rules_own_and_more_runs_give_more(plan):
    """row_powers is change_powers at the spreads scaled to n runs: at 4x the runs the sds halve."""
    from analysis.stats.confirmatory import change_powers

    row = plan.rows[4]
    z = plan.z(row, plan.test["looks"], plan.test["looks"])
    got = sv.row_powers(plan, row, 0.15, 0.04, 0.05, 400, 1600)
    want = change_powers(0.15, 0.02, 0.025, math.hypot(0.02, 0.025), z, plan.base.rule["change_margin"])
    assert got == want
    low, high = (
        sv.row_powers(plan, row, 0.15, 0.04, 0.05, 400, 400),
        sv.row_powers(plan, row, 0.15, 0.04, 0.05, 400, 4000),
    )
    assert high[0] > low[0] and high[1] >= low[1]


def test_quick_writes_into_scratch_only_and_resumes_with_no_new_run(tmp_path):
    out = tmp_path / "quick"
    cmd = [sys.executable, "-m", "analysis.survival", "--quick", "--out", str(out), "--workers", "1"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    first, page = (out / "survival.csv").read_text(), (out / "survival.md").read_bytes()
    assert "smoke" in first and b"**smoke**" in page
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 2 and "--resume it or --force" in again.stderr
    p = subprocess.run(cmd + ["--resume"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0 and (out / "survival.csv").read_text() == first
    assert (out / "survival.md").read_bytes() == page  # the page from the journal: the same bytes, whatever ran it
    import json

    parts = json.loads((out / "session.json").read_text())["parts"]
    assert len(parts) == 1 and parts[0]["runs_made"] > 0  # the resumed part made no run: not on record
    clash = subprocess.run(cmd[:3] + ["--quick", "--design"], cwd=ROOT, capture_output=True, text=True)
    assert clash.returncode == 2 and "not allowed with" in clash.stderr


def test_the_design_from_the_committed_pilot_gives_the_plans_runs(tmp_path, plan):
    """The committed [runs] are what --design makes of the committed pilot and plan v4's journals:
    nothing in them was set by hand. --pilot is refused outside --design."""
    design = sv.OUT / "design.json"
    cmd = [sys.executable, "-m", "analysis.survival", "--design", "--pilot", str(design), "--out", str(tmp_path)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    made = (tmp_path / "runs.toml").read_text().splitlines()
    committed = sv.PLAN.read_text().split("[runs]\n", 1)[1].splitlines()
    assert made == committed
    p = subprocess.run(cmd[:3] + ["--quick", "--pilot", str(design)], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 2 and "--pilot is for --design" in p.stderr


@pytest.mark.slow
def test_a_kill_9_mid_look_resumes_to_the_uninterrupted_report(tmp_path):
    """kill -9 while runs are being journaled (the last line may be cut), then --resume: the same
    csv as a session never interrupted; a second session on the folder meanwhile is refused."""
    import os
    import signal
    import time

    from analysis.campaign import lock_out

    whole, cut = tmp_path / "whole", tmp_path / "cut"
    cmd = [sys.executable, "-m", "analysis.survival", "--quick", "--workers", "1", "--out"]
    p = subprocess.run(cmd + [str(whole)], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    proc = subprocess.Popen(cmd + [str(cut)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = cut / "runs.jsonl"
    t0 = time.monotonic()
    while not (journal.exists() and journal.read_text().count("\n") >= 3) and time.monotonic() - t0 < 300:
        assert proc.poll() is None, "the session ended before it was killed"
        time.sleep(0.05)
    busy = subprocess.run(cmd + [str(cut), "--resume"], cwd=ROOT, capture_output=True, text=True)
    assert busy.returncode == 2 and "being written by another process" in busy.stderr, busy.stderr  # held
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = journal.read_text().count("\n")
    p = subprocess.run(cmd + [str(cut), "--resume"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "resuming: " in p.stderr and kept >= 3
    assert (cut / "survival.csv").read_text() == (whole / "survival.csv").read_text()
    assert lock_out(cut, "test")  # the killed and the resumed sessions hold it no more
