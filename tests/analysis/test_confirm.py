"""The confirmatory plan: its rule on known answers, power against closed forms and simulation,
the trend test, seeds from the plan's hash, resume and ledger, and the readings it adds."""

import csv
import json
import hashlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from analysis import plan as planmod
from analysis.stats.confirmatory import (
    decide_shift,
    gap_effect,
    mde,
    power,
    runs_for_power,
    simulated_power,
    sized_verdict,
    trend_test,
)
from bqlmj.config import default_config
from tests import ROOT


# --- the verdict rule ------------------------------------------------------------------------


NAN = math.nan


@pytest.mark.parametrize(
    "lo, hi, d_lo, d_hi, verdict",
    [
        (0.2, 0.6, -0.2, 0.3, "replicated"),  # an effect, and the difference from the paper's holds 0
        (0.2, 0.6, 0.0, 0.3, "replicated"),  # d_lo = 0 does not exclude 0
        (0.2, 0.6, -0.3, 0.0, "replicated"),  # nor does d_hi = 0
        (0.5, 0.9, 0.01, 0.4, "larger"),
        (0.05, 0.3, -0.5, -0.01, "smaller"),
        (0.01, 0.05, -0.5, -0.3, "smaller"),  # inside the margin but off 0: a small effect is still an effect
        (-0.6, -0.2, -1.0, -0.6, "reversed"),
        (-0.1, 0.1, -0.5, -0.3, "no effect"),  # the margin's edges count as inside
        (-0.1, 0.1, -0.1, 0.1, "no effect"),  # and so is a paper's effect below the margin: flagged apart
        (-0.05, 0.11, -0.2, 0.1, "inconclusive"),  # just past the margin, the paper's size not ruled out
        (-0.05, 0.11, -0.5, -0.01, "smaller"),  # no effect shown, and the paper's size ruled out
        (-0.3, 0.5, -0.7, 0.1, "inconclusive"),
        (0.0, 0.5, -0.2, 0.3, "inconclusive"),  # lo = 0 does not exclude 0
        (0.2, 0.6, NAN, NAN, "replicated"),  # no paper's e: the direction alone
    ],
)
def test_sized_verdict_and_its_boundaries(lo, hi, d_lo, d_hi, verdict):
    assert sized_verdict(lo, hi, d_lo, d_hi, margin=0.1) == verdict


def test_decide_shift_with_the_papers_own_error_on_synthetic_samples():
    rng = np.random.default_rng(3)
    base = rng.normal(100, 10, 400)  # B: gap 100 to best 0
    args = dict(best=0.0, alpha=0.05, m=10, margin=0.1, n_boot=1000)
    halved = rng.normal(50, 10, 400)  # e = 0.5, interval about +-0.02
    assert decide_shift(halved, base, paper=0.5, **args)["verdict"] == "replicated"
    assert decide_shift(halved, base, paper=0.3, **args)["verdict"] == "larger"
    assert decide_shift(halved, base, paper=0.7, **args)["verdict"] == "smaller"
    # The paper's own error widens the difference: 0.7 with a standard error 0.1 is consistent with 0.5.
    r = decide_shift(halved, base, paper=0.7, paper_sd=0.1, **args)
    assert r["verdict"] == "replicated" and r["diff_ci"][0] < 0 < r["diff_ci"][1]
    assert decide_shift(rng.normal(120, 10, 400), base, paper=0.5, **args)["verdict"] == "reversed"
    flat = decide_shift(rng.normal(100, 10, 400), base, paper=0.05, **args)
    assert flat["verdict"] == "no effect" and flat["paper_small"]  # the paper's 0.05 is below the margin too
    few = decide_shift(rng.normal(100, 10, 5), base[:5], paper=0.15, **args)  # 5 runs: wide both ways
    assert few["verdict"] == "inconclusive" and few["ci"][0] < 0 < few["ci"][1] and few["diff_ci"][0] < 0
    r = decide_shift(halved, base, paper=0.5, **args)
    assert r["effect"] == pytest.approx(gap_effect(halved, base, 0.0)) == pytest.approx(0.5, abs=0.02)
    assert r["ci"][0] < r["effect"] < r["ci"][1] and r["z"] == pytest.approx(norm.ppf(1 - 0.05 / 20))
    assert not r["paper_small"]


def test_an_interval_never_passes_e_1():
    """e = 1 - (mean A - best) / (mean B - best) <= 1: A cannot do better than the best value."""
    b = np.r_[np.full(50, 397.0), np.full(50, 420.0)]
    a = np.r_[np.full(99, 397.0), 398.0]
    r = decide_shift(a, b, best=397.0, paper=0.75, alpha=0.05, m=16, margin=0.1)
    assert r["ci"][1] == 1.0 and r["effect"] + r["z"] * r["sd"] > 1.0


def test_the_papers_standard_error_is_the_delta_method_on_its_means():
    from analysis.stats.confirmatory import paper_se

    # Table 4 against 3, bq-q's LE: 267.300 (Std. 37.850) against 298.405 (Std. 56.638), 100 runs each.
    se = paper_se(267.300, 298.405, 0.0, 37.850, 56.638, 100)
    ratio = 267.300 / 298.405
    assert se == pytest.approx(math.sqrt(37.850**2 / 100 + ratio**2 * 56.638**2 / 100) / 298.405)
    draws = [  # the same by simulation: e of two means of 100 normal runs
        1 - rng.normal(267.300, 37.850, 100).mean() / rng.normal(298.405, 56.638, 100).mean()
        for rng in [np.random.default_rng(9)]
        for _ in range(20000)
    ]
    assert np.std(draws) == pytest.approx(se, rel=0.03)


@pytest.mark.slow  # over 5 s (issue 34: the fast tier under 2 min)
def test_obrien_fleming_bounds_are_the_published_ones():
    from analysis.stats.confirmatory import look_runs, obf_bounds

    # Jennison & Turnbull (2000), Table 2.3: C_B(K, 0.05) = 1.977, 2.004, 2.024, 2.040 for K = 2..5.
    for k, c in ((2, 1.977), (3, 2.004), (4, 2.024), (5, 2.040)):
        bounds = obf_bounds(0.05, k)
        assert bounds[-1] == pytest.approx(c, abs=1e-3) and bounds[0] == pytest.approx(c * math.sqrt(k), abs=3e-3)
    assert obf_bounds(0.01, 1) == (pytest.approx(norm.ppf(0.995)),)
    assert look_runs(100, 3) == [34, 67, 100] and look_runs(5, 3) == [2, 4, 5]


@pytest.mark.slow  # over 3 s (issue 34: the fast tier under 2 min)
def test_the_sequential_rule_keeps_its_error_rate_under_the_null():
    """A claim of no true effect, looked at after 1/3, 2/3 and all of its runs with the plan's
    repeated intervals (O'Brien-Fleming z at each look), is called an effect (lo > 0 or hi < 0 at
    some look) at most alpha of the time; naive looks at the fixed z would err more."""
    from analysis.stats.confirmatory import boot_sd, look_runs, obf_bounds

    alpha, n, sims = 0.1, 60, 1500
    zs, fixed = obf_bounds(alpha, 3), norm.ppf(1 - alpha / 2)
    rng = np.random.default_rng(11)
    wrong = naive = 0
    for i in range(sims):
        a, b = rng.normal(100, 20, n), rng.normal(100, 20, n)
        hit = hit_naive = False
        for z, k in zip(zs, look_runs(n, 3)):
            e, sd = gap_effect(a[:k], b[:k], 0.0), boot_sd(a[:k], b[:k], 0.0, 200, i)
            hit = hit or abs(e) > z * sd
            hit_naive = hit_naive or abs(e) > fixed * sd
        wrong, naive = wrong + hit, naive + hit_naive
    se = math.sqrt(alpha * (1 - alpha) / sims)
    assert wrong / sims <= alpha + 2.5 * se  # 0.1 + 0.019
    assert naive / sims > alpha + 2.5 * se  # the looks would cost the error rate without the bounds


def test_always_is_an_exact_test_against_the_papers_count():
    from analysis.stats.confirmatory import clopper_pearson, decide_always

    assert decide_always(125, 125, 100, 100, 0.05, 16)["verdict"] == "replicated"
    assert decide_always(123, 125, 100, 100, 0.05, 16)["verdict"] == "replicated"  # two misses are within its error
    r = decide_always(110, 125, 100, 100, 0.05, 16)
    assert r["verdict"] == "smaller" and r["p"] < 0.05 / 16
    lo, hi = clopper_pearson(125, 125, 0.95)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1 / 125))  # the exact lower bound of 125 of 125


def test_decide_shift_ceiling_and_its_share():
    ones, args = np.ones(100), dict(best=1.0, paper=0.5, alpha=0.05, m=3, margin=0.1)
    at_91 = np.r_[np.ones(91), np.full(9, 0.9)]
    at_89 = np.r_[np.ones(89), np.full(11, 0.9)]
    assert decide_shift(ones, at_91, **args)["verdict"] == "not testable here"
    assert decide_shift(ones, at_89, **args)["verdict"] != "not testable here"
    # Both at another bound (the cart-pole's 5000-trial cap) is a ceiling too.
    cap = np.full(100, 5000.0)
    assert (
        decide_shift(cap, cap, best=0.0, paper=0.2, alpha=0.05, m=3, margin=0.1, bounds=(5000.0,))["verdict"]
        == "not testable here"
    )


# --- power -----------------------------------------------------------------------------------


def test_power_matches_the_normal_closed_form():
    # A tiny effect makes the ratio's delta term vanish: the two-sample z-test's textbook power.
    sigma, gap, e, n = 20.0, 100.0, 1e-3, 5_000_000
    delta = e * gap
    textbook = norm.cdf(delta / (sigma * math.sqrt(2 / n)) - norm.ppf(1 - 0.05 / 6))
    assert power(e, sigma, sigma, gap, n, 0.05, 3) == pytest.approx(textbook, abs=2e-3)
    n_textbook = 2 * ((norm.ppf(1 - 0.05 / 6) + norm.ppf(0.9)) * sigma / delta) ** 2
    assert runs_for_power(e, sigma, sigma, gap, 0.05, 3) == pytest.approx(n_textbook, rel=2e-3)
    n = runs_for_power(0.2, 30, 20, 100, 0.05, 5)
    assert power(0.2, 30, 20, 100, int(n), 0.05, 5) >= 0.9 > power(0.2, 30, 20, 100, int(n) - 1, 0.05, 5)
    e90 = mde(30, 20, 100, 60, 0.05, 5)
    assert power(e90, 30, 20, 100, 60, 0.05, 5) == pytest.approx(0.9, abs=1e-6)
    assert math.isnan(power(-0.1, 30, 20, 100, 60, 0.05, 5))  # no power against an effect the other way


def test_power_matches_simulation_of_the_rule():
    n, gap, sigma, e = 30, 100.0, 25.0, 0.17
    closed = power(e, sigma, sigma, gap, n, 0.05, 3)
    assert 0.4 < closed < 0.8
    sim = simulated_power(
        lambda r, k: r.normal(gap * (1 - e), sigma, k),
        lambda r, k: r.normal(gap, sigma, k),
        0.0,
        n,
        0.05,
        3,
        sims=400,
        n_boot=300,
        seed=1,
    )
    assert sim == pytest.approx(closed, abs=0.08)  # 400 simulations: sd about 0.025


# --- the trend test --------------------------------------------------------------------------


def _grid(rng, slope, n=60):
    return [[rng.normal(slope * k + s, 1.0, n) for k in range(5)] for s in range(5)]


def test_trend_on_a_monotone_a_reversed_and_a_flat_grid():
    rng = np.random.default_rng(5)
    up = trend_test(_grid(rng, 0.5), 0.05, 8, 0.05, n_boot=300)
    assert up["verdict"] == "replicated" and up["ci"][0] > 0
    assert trend_test(_grid(rng, -0.5), 0.05, 8, 0.05, n_boot=300)["verdict"] == "reversed"
    flat = trend_test(_grid(rng, 0.0, n=400), 0.05, 8, 0.05, n_boot=300)
    assert flat["verdict"] == "no effect" and abs(flat["tau"]) < 0.03
    # An exact, hand-counted case: one stratum, levels [0, 1] then [2, 0]: pairs (0<2, 0=0, 1<2, 1>0) -> (2-1)/4.
    assert trend_test([[np.array([0.0, 1.0]), np.array([2.0, 0.0])]], 0.05, 1, 0.05, n_boot=10)["tau"] == 0.25


# --- the plan: hash, seeds, freezing, resume, ledger -----------------------------------------


def test_the_plan_loads_and_its_paper_means_are_the_tables():
    from analysis.confirm import TABLES

    plan = planmod.load()
    assert plan.seed == int(hashlib.sha256(planmod.PLAN.read_bytes()).hexdigest()[:16], 16) >> 1
    tables = {t.number: t for t in TABLES}
    text_p = {"bq-q": 13.0, "bq-sarsa": 13.02, "bq-esl": 13.4}  # Example 1's text
    col = {"LE": "LE", "TS": "TS", "TLE": "TLE", "success": "Success", "trials": "Trial", "P_steps": "P"}
    for c in plan.claims:
        base = c.b
        baseline = {2: 1, 4: 3, 6: 5}[c.table]
        assert c.paper_b == tables[baseline].paper[base][col[c.metric]], c.id
        want = text_p[c.a] if c.metric == "P_steps" else tables[c.table].paper[c.a.removeprefix("bq-")][col[c.metric]]
        assert c.paper_a == want, c.id
        if c.metric in ("LE", "trials") and c.kind == "shift":  # the Std. the paper prints beside them
            assert c.paper_sd_b == tables[baseline].paper[base]["Std."], c.id
            assert c.paper_sd_a == tables[c.table].paper[c.a.removeprefix("bq-")]["Std."], c.id
        else:
            assert math.isnan(c.paper_sd_a) and math.isnan(c.paper_sd_b), c.id
    assert {c.family for c in plan.claims} <= set(plan.families) and len(plan.trends) == 8


def test_an_edited_plan_changes_the_seed_and_is_not_frozen(tmp_path):
    copy = tmp_path / "plan.toml"
    copy.write_bytes(planmod.PLAN.read_bytes() + b"# an edit\n")
    edited = planmod.load(copy)
    assert edited.seed != planmod.load().seed and edited.frozen_in() is None


@pytest.mark.slow
def test_bad_plans_are_one_line_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(planmod.PLAN.read_text().replace('family = "table6"', 'family = "nope"', 1))
    p = _confirm(tmp_path, "--plan", str(bad))
    assert p.returncode == 2 and "family 'nope' is not declared" in p.stderr and len(p.stderr.splitlines()) == 1
    bad.write_text("not = [toml")
    p = _confirm(tmp_path, "--plan", str(bad))
    assert p.returncode == 2 and "not valid TOML" in p.stderr


def _confirm(cwd, *args):
    return subprocess.run(
        [sys.executable, "-m", "analysis.confirm", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.mark.slow
def test_confirm_quick_resume_refusals_and_ledger(tmp_path):
    out, ledger = tmp_path / "out", tmp_path / "ledger.csv"
    p = _confirm(tmp_path, "--quick", "--out", str(out), "--ledger", str(ledger), "--workers", "2")
    assert p.returncode == 0, p.stderr[-2000:]
    text = (out / "REPRODUCTION.md").read_text()
    sha = hashlib.sha256(planmod.PLAN.read_bytes()).hexdigest()
    assert "Smoke test" in text and sha in text and "Eq. (3) beside Eq. (9)" in text and "Fig. 5 (cliffwalk)" in text
    rows = list(csv.DictReader(open(ledger)))
    assert len(rows) == 1 and rows[0]["plan_sha256"] == sha and int(rows[0]["claims"]) == len(planmod.load().claims)
    # A second run into the same folder is refused, unless it resumes or is forced.
    p = _confirm(tmp_path, "--quick", "--out", str(out), "--ledger", str(ledger))
    assert p.returncode == 2 and "--resume it or --force" in p.stderr
    runs = json.loads((out / "session.json").read_text())["runs"]
    p = _confirm(tmp_path, "--quick", "--out", str(out), "--ledger", str(ledger), "--resume")
    text = (out / "REPRODUCTION.md").read_text()
    assert p.returncode == 0 and text.count(f"Runs: {runs} in the journal") == 1, p.stderr[-500:]
    assert len(list(csv.DictReader(open(ledger)))) == 1  # a report regenerated from a finished journal adds none
    p = _confirm(tmp_path, "--quick", "--out", str(out), "--ledger", str(ledger), "--force")
    assert p.returncode == 0 and len(list(csv.DictReader(open(ledger)))) == 2  # every run appends its row
    # A resume under an edited plan is refused.
    edited = tmp_path / "plan.toml"
    edited.write_bytes(planmod.PLAN.read_bytes() + b"\n# edited after the run\n")
    p = _confirm(tmp_path, "--quick", "--out", str(out), "--ledger", str(ledger), "--resume", "--plan", str(edited))
    assert p.returncode == 2 and "made under plan" in p.stderr and len(p.stderr.splitlines()) == 1
    # A confirmatory run under a plan that is not committed as it is, is refused.
    p = _confirm(tmp_path, "--plan", str(edited), "--out", str(tmp_path / "c"))
    assert p.returncode == 2 and "not committed as it is" in p.stderr


def test_the_committed_report_is_the_confirmatory_run_of_the_committed_plan():
    report = ROOT / "analysis" / "report" / "REPRODUCTION.md"
    text = report.read_text()
    sha = hashlib.sha256(planmod.PLAN.read_bytes()).hexdigest()
    assert "This is the confirmatory run" in text and f"sha256 `{sha}`" in text
    assert f"Seed {planmod.load().seed} " in text
    rows = list(csv.DictReader(open(ROOT / "analysis" / "report" / "ledger.csv")))
    assert rows and rows[-1]["plan_sha256"] == sha and rows[-1]["frozen_in"]


# --- the readings the plan adds --------------------------------------------------------------


def test_bqsa_forward_update_by_eq3_and_by_eq9_on_a_hand_built_table():
    from bqlmj.methods import sarsa

    Q = np.array([[0.0, 0.0], [1.0, 3.0]])
    for reading, nxt in (("eq3", 1.0), ("eq9", 3.0)):
        cfg = default_config("cliffwalk", "bq-sarsa", sarsa_forward=reading, alpha=0.5, gamma=0.9)
        q = Q.copy()
        delta = sarsa.update(sarsa.params(cfg), q, 0, 0, -1.0, 1, 0, False, 1, ())
        assert delta == pytest.approx(-1.0 + 0.9 * nxt) and q[0, 0] == pytest.approx(0.5 * delta)
    with pytest.raises(ValueError, match="bq-sarsa only"):
        default_config("cliffwalk", "sarsa", sarsa_forward="eq9")


def test_bqsa_readings_learn_differently():
    from bqlmj.executor import run_one

    rows = {r: run_one(default_config("cliffwalk", "bq-sarsa", sarsa_forward=r), 0, 11) for r in ("eq3", "eq9")}
    assert rows["eq3"]["LE"] != rows["eq9"]["LE"]


def test_mountain_car_test_from_rest_keeps_the_drawn_positions():
    from bqlmj.tasks.mountaincar import starts

    drawn = starts(default_config("mountaincar", "q", test_starts="drawn"))
    rest = starts(default_config("mountaincar", "q", test_starts="rest"))
    assert np.array_equal(drawn[0], rest[0]) and np.array_equal(drawn[1][:, 0], rest[1][:, 0])
    assert np.all(rest[1][:, 1] == 0) and np.any(drawn[1][:, 1] != 0)
    with pytest.raises(ValueError, match="mountain car"):
        default_config("cliffwalk", "q", test_starts="rest")


@pytest.mark.slow
def test_calibrate_quick_writes_only_to_scratch(tmp_path):
    presets = ROOT / "bqlmj" / "presets"
    before = {f.name: f.read_bytes() for f in presets.iterdir()}
    p = subprocess.run(
        [sys.executable, "-m", "analysis.calibrate", "--quick", "--workers", "2"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )
    assert p.returncode == 0, p.stderr[-1000:]
    assert {f.name: f.read_bytes() for f in presets.iterdir()} == before
    assert (tmp_path / "calibration-quick" / "paper-calibrated.json").exists()
    assert (tmp_path / "calibration-quick" / "calibration.md").exists()


def test_the_readme_findings_are_what_the_committed_reports_give():
    from analysis.findings import block, readme_block

    assert readme_block() == block(), "run python -m analysis.findings --write after a new confirmatory run"


def test_the_physics_pages_survival_findings_are_what_the_committed_campaign_gives():
    from analysis.findings import S_END, S_START, doc_block, survival_block

    assert doc_block(start=S_START, end=S_END) == survival_block(), "run python -m analysis.findings --write"


def test_the_survival_line_counts_the_campaigns_verdicts_and_what_limits_the_open_rows(tmp_path, monkeypatch):
    """The findings' survival line from a made-up survival.csv: its counts per verdict, the
    cart-pole rows that hold, and the undecided ones' MDE, runs and margins (0.5 x |e base|)."""
    import csv as csvmod

    from analysis import findings

    rows = [
        dict(id="a", variant="rk4", task="cartpole", verdict="unchanged", holds="True", mde="0.05", n="800; 800"),
        dict(id="b", variant="friction", task="cartpole", verdict="inconclusive", holds="True", mde="0.08", n="900"),
        dict(id="c", variant="friction", task="cartpole", verdict="inconclusive", holds="False", mde="0.06", n="700"),
        dict(id="d", variant="rolling", task="mountaincar", verdict="weakened", holds="True", mde="0.01", n="50"),
    ]
    for r, e in zip(rows, ("0.1", "0.12", "-0.2", "0.3")):
        r.update(e_base=e, delta="-0.04", rel_margin="0.5", looks="4")
    (tmp_path / "s").mkdir()
    with open(tmp_path / "s" / "survival.csv", "w", newline="") as f:
        w = csvmod.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    monkeypatch.setattr(findings, "ROOT", tmp_path)
    line, figure = [x for x in findings._survival(tmp_path / "s") if x]
    assert figure == "![e on the base and on each change](s/survival.png)"
    assert "*unchanged* 1 (a on rk4 Delta e -0.04)" in line and "*weakened* 1 (d on rolling" in line
    assert "*inconclusive* 2" in line and "4 rows" in line and "4 looks" in line
    assert "in 2 of 3 rows, and 1 of them are decided" in line  # the mountain car's row is not the cart-pole's
    assert "MDE of 0.06-0.08 at their runs (at most 900 per arm) against margins of 0.06-0.10" in line
    assert findings._survival(tmp_path / "none") == []


def test_the_physics_pages_variant_findings_are_what_the_committed_study_gives():
    from analysis.findings import doc_block, variants_block

    assert doc_block() == variants_block(), "run python -m analysis.findings --write after the variant study"
    assert "**smoke**" not in doc_block()  # a decided study, not a smoke test


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["analysis.reproduce", "analysis.robustness"])
def test_a_second_session_into_a_folder_with_runs_is_refused(tmp_path, tool):
    (tmp_path / "runs.jsonl").write_text('{"cell": [], "run": 0, "row": {}}\n')
    p = subprocess.run(
        [sys.executable, "-m", tool, "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert p.returncode == 2 and "--resume it or --force" in p.stderr and len(p.stderr.splitlines()) == 1
    assert (tmp_path / "runs.jsonl").read_text().startswith('{"cell"')  # the earlier journal is kept


def _rerun_digest(cell_repr: str, runs: int, seed: int) -> str:
    import ast

    from analysis.confirm import rows_sha256
    from bqlmj.executor import run_one

    task, method, physics, overrides = ast.literal_eval(cell_repr)
    cfg = default_config(task, method, physics=physics, **dict(overrides))
    rows = [(k, {n: v for n, v in run_one(cfg, k, seed, curve=False).items() if n != "time_s"}) for k in range(runs)]
    return rows_sha256(rows)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["cliffwalk", "mountaincar", "cartpole"])
def test_the_code_still_gives_the_confirmatory_runs_bit_identical(task):
    """The committed digest of the confirmatory run: the cheapest cell of each task, re-run."""
    import json

    digest = json.loads((ROOT / "analysis" / "report" / "digest.json").read_text())
    mine = {c: d for c, d in digest.items() if c.startswith(f"('{task}',")}
    cell = min(mine, key=lambda c: mine[c]["runs"])
    assert _rerun_digest(cell, mine[cell]["runs"], planmod.load().seed) == mine[cell]["sha256"], cell


def test_the_physics_table_finds_a_known_shift_and_its_absence():
    from analysis.stats.confirmatory import delta_effect

    rng = np.random.default_rng(4)
    n, z = 400, norm.ppf(1 - 0.05 / 42)
    b_eq, b_mj = rng.normal(100, 10, n), rng.normal(100, 10, n)
    a_eq = rng.normal(80, 10, n)  # e = 0.2 on the equations
    same = delta_effect(a_eq, b_eq, a_eq + rng.normal(0, 1, n), b_mj, 0.0, z, 0.1)
    assert same["verdict"] == "physics-invariant" and abs(same["delta"]) < 0.05
    shifted = delta_effect(a_eq, b_eq, rng.normal(50, 10, n), b_mj, 0.0, z, 0.1)  # e = 0.5 on MuJoCo
    assert shifted["verdict"] == "differs" and shifted["ci"][0] < 0.3 < shifted["ci"][1]
    assert shifted["e_eq"] == pytest.approx(gap_effect(a_eq, b_eq, 0.0))
    few = delta_effect(a_eq[:6], b_eq[:6], a_eq[:6] + 30, b_mj[:6], 0.0, z, 0.1)
    assert few["verdict"] in ("inconclusive", "differs") and few["n"] == (6, 6)
    # The pairing: run k of an arm is run k on both physics; the shorter physics sets n.
    assert delta_effect(a_eq, b_eq, a_eq[:50], b_mj[:70], 0.0, z, 0.1)["n"] == (50, 70)


class _SyntheticStore:
    """Runs made up per (method, metric): a backward-Q method closes 90% of its baseline's gap.
    Records the most runs each cell is asked for."""

    def __init__(self, plan):
        self.plan, self.asked = plan, {}

    def ensure(self, cells, label=""):
        for cell in cells:
            self.asked[cell.key] = max(self.asked.get(cell.key, 0), cell.runs)

    def metric(self, cell, name):
        task, method, *_ = cell
        best = self.plan.best[name]
        gap = 1.0 if method.startswith("bq-") else 10.0
        rng = np.random.default_rng(abs(hash((task, method, name))) % 2**32)
        side = -1.0 if name == "success" else 1.0
        return best + side * (gap + rng.normal(0, 0.1, cell.runs) ** 2)

    def rows(self, cell):
        return [{"time_s": 0.0}] * cell.runs


@pytest.mark.slow  # over 5 s (issue 34: the fast tier under 2 min)
def test_a_claim_decided_at_an_interim_look_draws_no_more_runs(tmp_path):
    from analysis.store import Context
    from analysis.confirm import Session, decide_claims
    from analysis.stats.confirmatory import look_runs

    text = planmod.PLAN.read_text()
    if "looks = " not in text:
        text = text.replace("[test]\n", "[test]\nlooks = 3\n", 1)
    path = tmp_path / "plan.toml"
    path.write_text(text.replace("looks = 1", "looks = 3"))
    plan = planmod.load(path)
    assert plan.looks == 3
    s = Session(plan, Context(physics="mujoco-native", seed=0), "confirmatory")
    store = _SyntheticStore(plan)
    rows = decide_claims(s, store)
    assert {r["id"] for r in rows} == {c.id for c in plan.claims if c.task != "cliffwalk"}  # MuJoCo: no cliff walk
    for c in s.claims():
        row = next(r for r in rows if r["id"] == c.id)
        assert row["look"] == 1 and row["verdict"] in ("replicated", "larger", "smaller"), row
        for cell in s.claim_cells(c):
            assert store.asked[cell.key] == look_runs(c.runs, 3)[0] or any(  # no more than the first look's share,
                o is not c and cell.key in {x.key for x in s.claim_cells(o)}
                for o in s.claims()  # or a sharing claim's
            )
    biggest = max(s.claims(), key=lambda c: c.runs)
    drawn = max(store.asked[cell.key] for c in s.claims() for cell in s.claim_cells(c))
    assert drawn == look_runs(biggest.runs, 3)[0] < biggest.runs  # the trends' grid cells aside


@pytest.mark.slow
def test_an_interrupted_campaign_resumed_from_its_committed_files_is_bit_identical(tmp_path):
    """A quick campaign interrupted (SIGINT) after some runs; only what a commit keeps of its folder
    (plan.sha256, session.json, the compact runs.jsonl.gz: no working journal) copied to a fresh
    folder, as a clone would have it; --resume there gives the digests of an uninterrupted run."""
    import shutil
    import signal
    import time

    whole, cut, fresh = tmp_path / "whole", tmp_path / "cut", tmp_path / "fresh"
    env = {**__import__("os").environ, "PYTHONPATH": str(ROOT)}
    assert _confirm(tmp_path, "--quick", "--out", str(whole), "--workers", "2").returncode == 0
    p = subprocess.Popen(
        [sys.executable, "-m", "analysis.confirm", "--quick", "--out", str(cut), "--workers", "2"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # a suite run in the background ignores it
    )
    journal = cut / "runs.jsonl"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (journal.exists() and len(journal.read_text().splitlines()) >= 40):
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-1000:]
    fresh.mkdir()
    for name in ("plan.sha256", "session.json", "runs.jsonl.gz"):
        shutil.copy(cut / name, fresh / name)
    import gzip

    kept = len(gzip.decompress((fresh / "runs.jsonl.gz").read_bytes()).splitlines())
    assert 40 <= kept < len(gzip.decompress((whole / "runs.jsonl.gz").read_bytes()).splitlines())  # mid-campaign
    r = _confirm(tmp_path, "--quick", "--out", str(fresh), "--resume", "--workers", "2")
    assert r.returncode == 0, r.stderr[-1000:]
    assert json.loads((fresh / "digest.json").read_text()) == json.loads((whole / "digest.json").read_text())
    verdicts = [(row["id"], row["verdict"]) for row in csv.DictReader(open(fresh / "claims.csv"))]
    assert verdicts == [(row["id"], row["verdict"]) for row in csv.DictReader(open(whole / "claims.csv"))]
    parts = json.loads((fresh / "session.json").read_text())["parts"]
    total = json.loads((whole / "session.json").read_text())["runs"]
    assert [x["ended"] for x in parts] == ["interrupted", "finished"] and sum(x["runs_made"] for x in parts) == total
    assert parts[1]["resumed"] == kept and parts[1]["commit"]  # the second part took the cut part's runs
    text = (fresh / "REPRODUCTION.md").read_text()
    assert f"Runs: {total} in the journal" in text and "over 2 part(s) on record" in text
    assert (
        f"| interrupted | {parts[0]['runs_made']} | 0 |" in text
        and f"| finished | {parts[1]['runs_made']} | {kept} |" in text
    )


def test_findings_write_on_a_full_disk_leaves_each_page_whole(tmp_path, monkeypatch, capsys):
    """A disk that fills while the README's block is written: the page is as it was (no
    truncated README), no temporary file stays, and the error is one line with exit 1."""
    import errno
    import os

    from analysis import findings

    readme, doc = tmp_path / "README.md", tmp_path / "physics.md"
    before = (
        findings.ROOT.joinpath("README.md")
        .read_text()
        .replace(findings.block(), "<!-- findings:start -->\nold\n<!-- findings:end -->")
    )
    readme.write_text(before)
    doc.write_text(findings.PHYSICS_DOC.read_text())

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    def truncate_then_full(self, *a, **k):  # what write_text does on a full disk: the file is cut first
        open(self, "w").close()
        full()

    monkeypatch.setattr(os, "fsync", full)
    monkeypatch.setattr(Path, "write_text", truncate_then_full)
    assert findings.main(["--write", "--readme", str(readme), "--physics-doc", str(doc)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    assert open(readme).read() == before and sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "physics.md"]
