"""Reproducible, interruptible, resumable, clear about bad input and numerical faults."""

import json
import math
import signal
import time

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from numba import njit

import bqlmj  # noqa: F401
from bqlmj import config, tasks
from bqlmj.config import default_config
from bqlmj.methods import names
from bqlmj.learner import Learner, NumericalFault, Task, run, run_rng
from bqlmj.results import parse_rows
from bqlmj.train import main
from tests.cli import start, train

METHODS = names()

TIMING = {"time_s", "wall_time_s"}


def strip_timings(obj):
    if isinstance(obj, dict):
        return {k: strip_timings(v) for k, v in obj.items() if k not in TIMING}
    return obj


def rows_without_time(path):
    """The rows without their timings; a NaN (a mountain-car run with no test success has no
    TLE) as the string "nan", so that equal rows compare equal."""
    return [
        {k: "nan" if isinstance(v, float) and v != v else v for k, v in r.items() if k != "time_s"}
        for r in parse_rows(path)
    ]


# --- reproducibility ---------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("physics", ["equations", "mujoco", "mujoco-native"])
def test_summary_and_runs_identical_whatever_workers(tmp_path, physics):
    args = [
        "mountaincar",
        "--method",
        "q",
        "bq-sarsa",
        "--runs",
        "3",
        "--episodes",
        "8",
        "--test-episodes",
        "2",
        "--physics",
        physics,
        "--no-record",
    ]
    for w in ("1", "2"):
        assert train(*args, "--workers", w, "--out", str(tmp_path / w)).returncode == 0
    a, b = (json.loads((tmp_path / w / "summary.json").read_text()) for w in ("1", "2"))
    a["command"] = b["command"] = None
    assert strip_timings(a) == strip_timings(b)
    assert rows_without_time(tmp_path / "1" / "runs.csv") == rows_without_time(tmp_path / "2" / "runs.csv")
    assert a["partial"] is False and a["finished_runs"] == 6
    if physics != "equations":
        digest = a["models"]["mountaincar"]  # sha256 of the MJCF and of the compiled model
        assert len(digest["files"]["mountain_car.xml"]) == 64 and len(digest["compiled"]) == 64
    # A run recomputed alone equals its row.
    row = parse_rows(tmp_path / "1" / "runs.csv")[4]
    cfg = default_config("mountaincar", row["method"], physics=physics, episodes=8, test_episodes=2)
    alone = run(cfg, row["run"], row["seed"])
    assert all(alone[k] == row[k] or (math.isnan(alone[k]) and math.isnan(row[k])) for k in alone if k != "time_s")


# --- interruption and resume ----------------------------------------------------------

SLOW = [
    "cartpole",
    "--method",
    "q",
    "bq-q",
    "--runs",
    "40",
    "--physics",
    "mujoco",
    "--seed",
    "3",
    "--episodes",
    "200",
    "--max-steps",
    "5000",
]


def wait_for_rows(out, n, proc, limit=240):
    t0 = time.time()
    while time.time() - t0 < limit:
        if (out / "runs.csv").exists() and len((out / "runs.csv").read_text().splitlines()) > n:
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
    raise AssertionError("no finished run in time")


@pytest.mark.slow
@pytest.mark.parametrize("sig,code,workers", [(signal.SIGINT, 130, "2"), (signal.SIGTERM, 143, "1")])
def test_interrupt_keeps_finished_runs_and_resume_completes_them(tmp_path, sig, code, workers):
    out = tmp_path / "run"
    proc = start(*SLOW, "--workers", workers, "--out", str(out))
    wait_for_rows(out, 2, proc)
    t0 = time.time()
    proc.send_signal(sig)
    proc.wait(timeout=30)
    stopped_in = time.time() - t0
    assert proc.returncode == code and stopped_in < 3.0, (proc.returncode, stopped_in)
    err = proc.stderr.read()
    assert "--resume" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    kept = parse_rows(out / "runs.csv")
    assert summary["partial"] is True and summary["finished_runs"] == len(kept) >= 2
    assert len(kept) < 80 and not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files
    # Resume: finished runs are not redone and the final runs.csv equals an uninterrupted run's.
    p = train(*SLOW, "--workers", "2", "--resume", str(out), "--no-record")
    assert p.returncode == 0, p.stderr
    whole = tmp_path / "whole"
    assert train(*SLOW, "--workers", "2", "--out", str(whole), "--no-record").returncode == 0
    assert rows_without_time(out / "runs.csv") == rows_without_time(whole / "runs.csv")
    resumed = parse_rows(out / "runs.csv")
    assert [r for r in resumed if (r["method"], r["run"]) in {(k["method"], k["run"]) for k in kept}] == kept
    a, b = (json.loads((d / "summary.json").read_text()) for d in (out, whole))
    assert a["resume_commands"] and strip_timings({**a, "resume_commands": None, "command": None}) == strip_timings(
        {**b, "resume_commands": None, "command": None}
    )


def test_resume_refuses_another_configuration(tmp_path, capsys):
    args = ["cliffwalk", "--method", "q", "--runs", "2", "--episodes", "10", "--workers", "1", "--no-record"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main([*args, "--alpha", "0.5", "--resume", str(tmp_path)]) == 2
    assert "configuration differs" in capsys.readouterr().err
    assert main([*args, "--resume", str(tmp_path / "nowhere")]) == 2
    assert "no summary.json" in capsys.readouterr().err
    assert main([*args, "--resume", str(tmp_path), "--force"]) == 2
    assert "neither --out nor --force" in capsys.readouterr().err


# --- bad input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "content,fragment",
    [
        (None, "does not exist"),
        ("<mujoco><worldbody>", "does not load"),
        (
            "<mujoco><worldbody><body name='arm'><joint name='slide' type='slide'/>"
            "<inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/></body></worldbody></mujoco>",
            "no joint named 'hinge'",
        ),
        ("WRONG_TIMESTEP", "has timestep 0.5; the mountaincar needs 1.0"),
    ],
)
def test_bad_model_file(tmp_path, capsys, content, fragment):
    if content == "WRONG_TIMESTEP":
        from bqlmj.mujoco_backend import model_path

        content = model_path("mountain_car.xml").read_text().replace('timestep="1"', 'timestep="0.5"')
    f = tmp_path / "m.xml"
    if content is not None:
        f.write_text(content)
    out = tmp_path / "out"
    assert main(["mountaincar", "--physics", "mujoco", "--model-file", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_model_file_needs_mujoco(capsys, tmp_path):
    assert main(["cartpole", "--physics", "equations", "--model-file", "x.xml", "--out", str(tmp_path / "o")]) == 2
    assert "needs --physics mujoco" in capsys.readouterr().err


FIELDS = [n for n in config.settings() if n not in ("physics", "model_file")]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=st.sampled_from(["cliffwalk", "mountaincar", "cartpole"]),
    method=st.sampled_from(METHODS),
    field=st.sampled_from(sorted(FIELDS)),
    value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10**6), st.booleans()),
)
def test_configurations_are_rejected_or_run(task, method, field, value):
    from bqlmj import tasks

    owned = tasks.own_settings()
    small = dict(episodes=3, max_steps=60, test_max_steps=20, test_episodes=2)
    small = {k: v for k, v in small.items() if k != field and (k not in owned or task in owned[k][1])}  # its own
    try:
        cfg = default_config(task, method, **{field: value}, **small)
    except (ValueError, TypeError) as e:
        assert str(e)  # a message naming the problem
        return
    try:
        r = run(cfg, 0, 0)
    except NumericalFault as e:  # e.g. q_init = 1e308 overflows: reported, not silent
        assert "episode" in str(e) and "step" in str(e)
        return
    assert set(r) >= {"time_s"}


@settings(max_examples=100, deadline=None)
@given(state=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=5))
def test_env_states_are_accepted_or_rejected(state):
    for env_id in ("bqlmj/CartPole-v0", "bqlmj/MountainCar-v0"):
        env = gym.make(env_id)
        try:
            obs, _ = env.reset(options={"state": state})
        except ValueError as e:
            assert "state" in str(e)
            continue
        np.testing.assert_array_equal(obs, np.asarray(state))
        try:
            obs, r, *_ = env.step(0)
        except ValueError as e:  # a start the dynamics overflow from: said, not a NaN observation
            assert "became non-finite" in str(e)
            continue
        assert np.all(np.isfinite(obs)) and math.isfinite(r)


@pytest.mark.parametrize(
    "state", [[0j, 0, 0, 0], ["0", "0", "0", "0"], [True, 0.0, 0.0, 0.0], [False] * 4, [None, 0, 0, 0]]
)
def test_env_rejects_non_real_states(state):
    env = gym.make("bqlmj/CartPole-v0")
    with pytest.raises(ValueError, match="finite real numbers"):
        env.reset(options={"state": state})


def test_env_rejects_bool_actions_and_says_when_the_state_overflows():
    env = gym.make("bqlmj/CartPole-v0").unwrapped
    env.reset(seed=0)
    for bad in (True, False, 2.0, "1", -1, 5):
        with pytest.raises(ValueError, match="action must be an integer"):
            env.step(bad)
    env.reset(options={"state": [0.0, 0.0, 0.01, 1e308]})
    with pytest.raises(ValueError, match="became non-finite"):
        env.step(2)


# --- numerical faults ------------------------------------------------------------------


@njit
def nan_step(state, action, p):
    state[0] += 1.0
    if state[0] >= 7.0:
        state[1] = np.nan
    return -1.0, False


@njit
def observe0(state):
    return 0


@njit
def reset0(rng, state):
    state[1] = 0.0  # state[0] counts steps across episodes: the NaN comes at the 7th step overall


@pytest.mark.slow
def test_nan_state_is_reported_with_episode_and_step():
    cfg = default_config("cartpole", "q", max_steps=5)
    learner = Learner(cfg, Task("toy", nan_step, np.zeros(1), observe0, reset0, 1, 5, 2), run_rng(0, 0))
    with pytest.raises(NumericalFault, match=r"non-finite state or reward in learn episode 1, step 1"):
        learner.phase("learn", 10)


def test_nan_q_value_is_reported():
    cfg = default_config("cliffwalk", "q")
    learner = Learner(cfg, tasks.make("cliffwalk"), run_rng(0, 0))
    learner.Q[:] = np.nan
    with pytest.raises(NumericalFault, match=r"non-finite Q-value in learn episode 0, step 0"):
        learner.phase("learn", 3)


def test_temperature_fault_from_the_command_line(tmp_path, capsys):
    # 1e-320 is a positive temperature, but 1/T overflows: detected where it arises.
    assert (
        main(
            [
                "cliffwalk",
                "--method",
                "sarsa",
                "--runs",
                "1",
                "--workers",
                "1",
                "--t0",
                "1e-320",
                "--t-min",
                "1e-320",
                "--out",
                str(tmp_path),
                "--no-record",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "sarsa run 0 (seed 0): non-finite temperature in learn episode 0, step 0" in err
    assert json.loads((tmp_path / "summary.json").read_text())["partial"] is True


def _executor_rows(monkeypatch, solo_s):
    from bqlmj import executor

    monkeypatch.setattr(executor, "SOLO_S", solo_s)
    jobs = [(default_config("cliffwalk", m, episodes=20), k, 3) for m in ("q", "bq-q") for k in range(4)]
    with executor.Executor(2) as ex:
        rows = list(ex.imap(jobs))
        pooled = ex.pool is not None
    return pooled, sorted((r["method"], r["run"], r["LE"], r["TS"]) for r in rows)


def test_a_sweep_of_a_second_runs_in_process_and_a_longer_one_hands_the_rest_to_workers(monkeypatch):
    solo, solo_rows = _executor_rows(monkeypatch, 60.0)
    pool, pool_rows = _executor_rows(monkeypatch, 0.0)
    assert not solo and pool  # no worker started for 8 runs of milliseconds; at SOLO_S = 0 the pool took the rest
    assert solo_rows == pool_rows and len(pool_rows) == 8  # no job lost or doubled at the hand-over
