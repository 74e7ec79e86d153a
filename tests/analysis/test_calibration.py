"""Issue 11: presets as data, the calibration search, the steps-from-P metric, the verdict rule."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from analysis import calibrate as cal
from analysis import plan as planmod
from analysis.calibrate import Result, best, fit_grid, grid
from analysis.cartpole_gap import cumulative_trials
from analysis.stats.exploratory import compare, holm, hodges_lehmann
from bqlmj import config, tasks
from bqlmj.config import default_config
from bqlmj.learner import Learner, run, run_rng
from bqlmj.tasks.cliffwalk import test as cliffwalk_test
from bqlmj.tasks import cliffwalk

N, E, S, W = range(4)


# --- the search ------------------------------------------------------------------------------


def test_grid_search_recovers_a_known_optimum():
    points = grid(x=[0.0, 1.0, 2.0, 3.0], **{"y,z": [(-1.0, 5.0), (0.0, 6.0), (1.0, 7.0)]})
    assert len(points) == 12 and points[0] == {"x": 0.0, "y": -1.0, "z": 5.0}
    loss = lambda p: (p["x"] - 2.0) ** 2 + (p["y"] + 1.0) ** 2 + (0.0 if p["z"] == p["y"] + 6 else 100.0)  # noqa: E731
    assert best(fit_grid(points, loss)) == (0.0, {"x": 2.0, "y": -1.0, "z": 5.0})
    # A NaN loss (a metric with no finite run) never wins.
    assert best(fit_grid(points, lambda p: math.nan if p["x"] == 2.0 else loss(p)))[1]["x"] != 2.0


def test_shared_reading_minimizes_the_summed_best_losses():
    # Two rows, two readings: row a prefers reading 0 a little, row b prefers reading 1 a lot.
    points = grid(x=[0.0, 1.0, 2.0])
    optimum = {("a", 0): 0.0, ("a", 1): 1.0, ("b", 0): 2.0, ("b", 1): 1.0}
    penalty = {("a", 0): 0.0, ("a", 1): 0.5, ("b", 0): 3.0, ("b", 1): 0.0}
    readings = [{"integrator": "explicit"}, {"integrator": "semi-implicit"}]
    r = Result(
        fit=None,
        readings=readings,
        scored={
            key: fit_grid(points, lambda p, key=key: (p["x"] - optimum[key]) ** 2 + penalty[key]) for key in optimum
        },
    )
    assert r.best_reading() == (0.5, readings[1])
    assert r.best_point("a") == (0.5, {"x": 1.0}) and r.best_point("b") == (0.0, {"x": 1.0})
    # Conditioned (how "literal" keeps explicit Euler): the best among the agreeing readings.
    assert r.best_reading({"integrator": "explicit"}) == (3.0, readings[0])
    assert r.best_point("b", {"integrator": "explicit"}) == (3.0, {"x": 2.0})


# --- presets as data -------------------------------------------------------------------------


def _write_preset(folder, name, tasks):
    folder.mkdir(exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps({"name": name, "tasks": tasks}))


def test_a_changed_preset_file_changes_trains_defaults(tmp_path, monkeypatch):
    from bqlmj.train import main

    presets = tmp_path / "presets"
    _write_preset(
        presets,
        "paper-calibrated",
        {"cliffwalk": {"all": {"t0": 3.25, "test_policy": "greedy"}, "methods": {"sarsa": {"t_decay": 0.9}}}},
    )
    monkeypatch.setattr(config, "PRESET_DIR", presets)
    q, bq_sarsa = default_config("cliffwalk", "q"), default_config("cliffwalk", "bq-sarsa")
    assert q.t0 == 3.25 and q.t_decay == 0.98 and q.preset == "paper-calibrated"
    assert bq_sarsa.t0 == 3.25 and bq_sarsa.t_decay == 0.9  # a bq- method takes its base method's values
    assert default_config("cliffwalk", "q", t0=0.5).t0 == 0.5  # every field still overrides
    assert default_config("cliffwalk", "q", preset="uncalibrated").t0 == 1.0
    out = tmp_path / "run"
    assert (
        main(
            [
                "cliffwalk",
                "--method",
                "q",
                "sarsa",
                "--runs",
                "1",
                "--episodes",
                "5",
                "--workers",
                "1",
                "--no-record",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    doc = json.loads((out / "summary.json").read_text())
    assert doc["preset"] == "paper-calibrated" and doc["config"]["q"]["t0"] == 3.25
    assert doc["config"]["sarsa"]["t_decay"] == 0.9 and doc["config"]["q"]["preset"] == "paper-calibrated"


def test_bad_presets_are_one_line_errors(tmp_path, monkeypatch, capsys):
    from bqlmj.train import main

    presets = tmp_path / "presets"
    _write_preset(presets, "paper-calibrated", {"cliffwalk": {"all": {"no_such_field": 1}}})
    monkeypatch.setattr(config, "PRESET_DIR", presets)
    with pytest.raises(ValueError, match="no_such_field"):
        default_config("cliffwalk", "q")
    (presets / "literal.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        default_config("cliffwalk", "q", preset="literal")
    monkeypatch.chdir(tmp_path)
    assert main(["cliffwalk", "--preset", "nosuch"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown preset 'nosuch'" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def test_the_shipped_presets_load_and_differ_where_documented():
    cal = {t: {m: default_config(t, m) for m in ("q", "sarsa", "sa-q", "eql", "adaptive-q")} for t in tasks.names()}
    lit = {t: {m: default_config(t, m, preset="literal") for m in cal[t]} for t in tasks.names()}
    for t in tasks.names():
        for m in cal[t]:
            assert cal[t][m].preset == "paper-calibrated" and lit[t][m].integrator == "explicit"
            if t != "cartpole":  # literal differs from the calibrated preset in the cart-pole's integration only
                assert dataclass_fields(cal[t][m], "preset") == dataclass_fields(lit[t][m], "preset")


def dataclass_fields(cfg, *leave_out):
    return {k: v for k, v in cfg.to_dict().items() if k not in leave_out}


def test_integrator_validation_and_mujoco_native():
    assert default_config("cartpole", "q", physics="mujoco-native").integrator == "semi-implicit"
    with pytest.raises(ValueError, match="mujoco-native integrates with mj_step"):
        default_config("cartpole", "q", physics="mujoco-native", integrator="explicit")
    for task, value in (("mountaincar", "semi-implicit"), ("cliffwalk", "explicit")):  # the cart-pole's setting
        with pytest.raises(ValueError, match="integrator is a setting of the cart-pole balancing"):
            default_config(task, "q", integrator=value)
    with pytest.raises(ValueError, match="integrator must be one of"):
        default_config("cartpole", "q", integrator="rk4")
    with pytest.raises(ValueError, match="test_policy must be one of"):
        default_config("cliffwalk", "q", test_policy="random")


# --- steps from P ----------------------------------------------------------------------------


def _policy_q(moves: dict) -> np.ndarray:
    """A Q table whose greedy action in cell (row, col) is moves[(row, col)] (default north)."""
    Q = np.zeros((cliffwalk.N_CELLS, cliffwalk.N_ACTIONS))
    for (row, col), a in moves.items():
        Q[row * cliffwalk.N_COLS + col, a] = 1.0
    return Q


def _p_steps(moves):
    cfg = default_config("cliffwalk", "q", preset="uncalibrated")
    learner = Learner(cfg, tasks.make("cliffwalk"), run_rng(0, 0))
    learner.Q[:] = _policy_q(moves)
    return cliffwalk_test(cfg, learner)["P_steps"]


def test_steps_from_p_on_hand_built_q_tables():
    optimal = {(4, 0): N, **{(3, c): E for c in range(11)}, (3, 11): S}
    assert _p_steps(optimal) == 13 == cliffwalk.shortest_path_length(cliffwalk.BOTTOM_LEFT)
    detour = {(4, 0): N, (3, 0): N, **{(2, c): E for c in range(11)}, (2, 11): S, (3, 11): S}
    assert _p_steps(detour) == 15
    loop = {(4, 0): N, (3, 0): S}  # P -> (3, 0) -> P -> ...: never arrives
    assert _p_steps(loop) == 40
    cliff = {(4, 0): E}  # into the cliff: back to P, forever
    assert _p_steps(cliff) == 40


def test_p_steps_is_a_column_of_every_cliff_run():
    row = run(default_config("cliffwalk", "bq-q", preset="uncalibrated", episodes=50), 0, 0)
    assert 13 <= row["P_steps"] <= 40


# --- test phase readings ---------------------------------------------------------------------


def test_boltzmann_test_phase_changes_only_the_test():
    base = default_config(
        "mountaincar", "q", preset="uncalibrated", episodes=30, test_episodes=10, t_min=0.2, t_decay=0.99
    )
    greedy, boltz = run(base, 0, 0), run(base.replace(test_policy="boltzmann"), 0, 0)
    assert greedy["LE"] == boltz["LE"] and greedy["cumulative"] == boltz["cumulative"]  # learning is the same
    assert (greedy["TLE"], greedy["success"]) != (boltz["TLE"], boltz["success"])


def test_cumulative_steps_reading():
    assert cumulative_trials([100] * 1300) == 1200  # 1200 trials of 100 steps reach 120,000
    assert cumulative_trials([50_000, 50_000, 30_000]) == 3
    assert cumulative_trials([10] * 7) == 7  # never reached: the run's trials


# --- the verdict rule ------------------------------------------------------------------------


def test_direction_and_p_agree_where_mean_and_median_disagree():
    rng = np.random.default_rng(0)
    b = rng.normal(100, 5, 60)
    a = rng.normal(90, 5, 60)
    a[:4] = 5000.0  # a heavy tail: a's mean is above b's, most of a is below b
    assert a.mean() > b.mean() and np.median(a) < np.median(b)
    r = compare(a, b, "lower")
    assert r["mean_diff"] > 0 and r["effect"] < 0 and r["ci"][1] < 0 and r["side"] == -1
    assert r["p"] < 1e-6 and r["verdict"] == "replicated"
    assert compare(a, b, "higher")["verdict"] == "not replicated"


def test_hodges_lehmann_on_an_exact_shift():
    rng = np.random.default_rng(1)
    b = rng.normal(0, 1, 40)
    est, (lo, hi) = hodges_lehmann(b + 3.0, b)
    assert est == pytest.approx(3.0) and lo <= 3.0 <= hi and hi - lo < 1.5


def test_holm_on_a_known_set():
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    adjusted = holm([0.2, math.nan, 0.01])
    assert adjusted[0] == pytest.approx(0.2) and math.isnan(adjusted[1]) and adjusted[2] == pytest.approx(0.02)


def test_ceiling_is_not_testable_and_nans_are_counted():
    ones = np.ones(100)
    near = np.r_[np.ones(95), np.full(5, 0.975)]
    assert compare(ones, near, "higher", bounds=(1.0, 0.0))["verdict"] == "not testable here"
    assert compare(ones, np.full(100, 0.5), "higher", bounds=(1.0, 0.0))["verdict"] == "replicated"
    r = compare(np.r_[np.arange(20.0), [math.nan] * 3], np.arange(20.0) + 5, "lower")
    assert r["nan"] == (3, 0) and r["n"] == (20, 20)


# --- end to end ------------------------------------------------------------------------------


@pytest.mark.slow
def test_calibrate_quick_end_to_end(tmp_path):
    out, presets = tmp_path / "report", tmp_path / "presets"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "analysis.calibrate",
            "--quick",
            "--out",
            str(out),
            "--presets",
            str(presets),
            "--workers",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    text = (out / "calibration.md").read_text()
    assert "QUICK MODE" in text and "## Fitted values" in text and "ours beside the paper" in text
    cal = json.loads((presets / "paper-calibrated.json").read_text())
    lit = json.loads((presets / "literal.json").read_text())
    assert cal["tasks"]["cartpole"]["all"]["integrator"] in ("explicit", "semi-implicit")
    assert lit["tasks"]["cartpole"]["all"]["integrator"] == "explicit"
    assert set(cal["tasks"]["cliffwalk"]["methods"]) == {"q", "sarsa", "sa-q", "eql", "esl", "adaptive-q"}
    assert set(cal["tasks"]["mountaincar"]["all"]) == {"test_policy", "starts", "test_starts"}
    # No backward-Q method is ever a target or a scope.
    assert "bq-" not in json.dumps(cal) and "| bq-" not in text
    cfg = default_config("cliffwalk", "sa-q", preset=str(presets / "paper-calibrated.json"))
    assert cfg.t0 == cal["tasks"]["cliffwalk"]["methods"]["sa-q"]["t0"]


def test_calibrate_refuses_an_unwritable_folder_before_searching():
    p = subprocess.run(
        [sys.executable, "-m", "analysis.calibrate", "--quick", "--out", "/proc/forbidden"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "cannot be written" in p.stderr and len(p.stderr.strip().splitlines()) == 1


class _Store:
    """A store whose cells hold given columns (the calibration's loss reads only means and spreads)."""

    def __init__(self, values):
        self.values = values

    def metric(self, cell, name):
        return np.asarray(self.values[name], float)


def test_the_v3_loss_lets_no_unreachable_column_dominate():
    """Cliff Q's row (the paper: LE 35.767, Std. 10.868 over 100 runs): a point that meets every
    column but LE, which it misses by 15 of the paper's standard errors (1.0868), against a point
    that misses every column by 2 scales. Under v2's square loss the LE miss decides (the second
    wins); under v3's cauchy loss the first point, right on five columns of six, wins."""
    from analysis.calibrate import LOSSES, row_loss, scale_of

    paper = cal.BASELINES["cliffwalk"]["q"]
    plan = planmod.load().doc["calibration"]
    assert scale_of(plan, "LE", paper, "cliffwalk") == pytest.approx(10.868 / 10)
    assert scale_of(plan, "TLE", cal.BASELINES["mountaincar"]["q"], "mountaincar") == pytest.approx(11.8804)
    se = 10.868 / 10
    metrics = ("LE", "cumulative", "TS", "P_steps")
    near_but_le = _Store(
        {"LE": [35.767 - 15 * se] * 2, "cumulative": [-35.492] * 2, "TS": [405.22] * 2, "P_steps": [13.74] * 2}
    )
    off_by_two = _Store(
        {"LE": [35.767 + 2 * se] * 2, "cumulative": [-35.492 + 2 * se] * 2, "TS": [425.22] * 2, "P_steps": [15.74] * 2}
    )
    for loss, first_wins in (("square", False), ("cauchy", True)):
        c = {**plan, "loss": loss}
        a = row_loss(c, near_but_le, None, "q", metrics, "cliffwalk")
        b = row_loss(c, off_by_two, None, "q", metrics, "cliffwalk")
        assert (a < b) == first_wins, (loss, a, b)
    assert LOSSES["cauchy"](1.0) == pytest.approx(math.log(2))
