"""The paper's protocols on tiny budgets: metric consistency, sharing, determinism."""

import numpy as np
import pytest

from bqlmj import tasks
from bqlmj.config import default_config
from bqlmj.methods import names
from bqlmj.learner import Learner, run, run_rng
from bqlmj.tasks import cliffwalk
from bqlmj.tasks.mountaincar import starts as mountaincar_starts
from tests.cli import train

METHODS = names()


def no_time(r):
    return {k: v for k, v in r.items() if k != "time_s"}


@pytest.mark.parametrize("method", METHODS)
def test_cliffwalk_metrics_are_consistent(method):
    r = run(default_config("cliffwalk", method, episodes=60), 0, 1)
    assert tuple(r) == tasks.get("cliffwalk").protocol.metrics
    assert 0.0 <= r["success"] <= 1.0
    assert r["TS"] >= 397  # the shortest-path floor over the 49 test starts
    assert r["TS"] <= 49 * 40
    if r["success"] == 1.0:
        assert r["TS"] < 49 * 40
    assert r["LE"] >= 1 and r["cumulative"] <= 10 - 1 + 1e-9  # at best: one step to the goal


@pytest.mark.slow
@pytest.mark.parametrize("method", ["q", "bq-esl", "adaptive-q"])
def test_mountaincar_metrics_are_consistent(method):
    r = run(default_config("mountaincar", method, episodes=20, test_episodes=10), 0, 1)
    assert tuple(r) == tasks.get("mountaincar").protocol.metrics
    assert 1 <= r["LE"] <= 2500 and 0 <= r["success"] <= 1
    assert np.isnan(r["TLE"]) or 1 <= r["TLE"] <= 2500
    # cumulative = mean return: 200 at the goal and -1 for each other step, so bounded by LE.
    assert r["cumulative"] <= 200 - r["LE"] + 1 + 1e-9


def test_mountaincar_starts_are_shared_and_fixed():
    a = mountaincar_starts(default_config("mountaincar", "q"))
    b = mountaincar_starts(default_config("mountaincar", "bq-esl"))
    assert a[0].shape == (300, 2) and a[1].shape == (40, 2)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0][:40], a[1])
    c = mountaincar_starts(default_config("mountaincar", "q", protocol_seed=7))
    assert not np.array_equal(a[0], c[0])


def _q_after_cut_off_episodes(method, **kw):
    cfg = default_config("mountaincar", method, max_steps=20, **kw)
    learner = Learner(cfg, tasks.make("mountaincar"), run_rng(0, 0))
    starts = np.tile([-0.5, 0.0], (10, 1))  # 20 steps from rest in the valley cannot reach x = 0.5
    phase = learner.phase("learn", 10, starts=starts)
    assert not phase.terminated.any() and (phase.steps == 20).all()
    return learner.Q


@pytest.mark.slow
def test_no_backward_replay_after_a_cut_off_episode():
    q = _q_after_cut_off_episodes("q")
    assert np.array_equal(q, _q_after_cut_off_episodes("bq-q"))
    assert not np.array_equal(q, _q_after_cut_off_episodes("bq-q", replay_cutoff=True))


def test_backward_replay_changes_the_cliff_run():
    q = no_time(run(default_config("cliffwalk", "q", episodes=50), 0, 2))
    bq = no_time(run(default_config("cliffwalk", "bq-q", episodes=50), 0, 2))
    assert q != bq


def test_cartpole_protocol():
    r = run(default_config("cartpole", "bq-sarsa", episodes=40, max_steps=400), 0, 5)
    assert tuple(r) == tasks.get("cartpole").protocol.metrics
    assert 1 <= r["trials"] <= 40 and r["failed"] in (0, 1)
    if r["failed"]:
        assert r["trials"] == 40 and r["steps"] < 40 * 400
    else:
        assert r["steps"] >= 400  # the successful trial alone balanced max_steps
    # A success length of 1 step: the first trial succeeds unless it fails on its first step.
    assert run(default_config("cartpole", "q", max_steps=1), 0, 5)["trials"] == 1


@pytest.mark.slow
@pytest.mark.parametrize("task", ["cliffwalk", "mountaincar", "cartpole"])
def test_runs_are_reproducible_and_independent(task):
    kw = dict(episodes=20) if task != "cartpole" else dict(episodes=20, max_steps=500)
    cfg = default_config(task, "bq-sa-q", **kw)
    a, b = no_time(run(cfg, 3, 9)), no_time(run(cfg, 3, 9))
    assert a == b
    others = [no_time(run(cfg, k, 9)) for k in range(3)] + [no_time(run(cfg, 3, 10))]
    assert any(o != a for o in others)


def test_cliff_test_phase_is_greedy_on_the_learned_table():
    # After learning, a bq-q run on the paper's budget finds near-shortest paths.
    r = run(default_config("cliffwalk", "bq-q"), 0, 0)
    assert r["success"] == 1.0 and r["TS"] < 397 * 1.2
    assert len(cliffwalk.START_CELLS) == 49


def test_a_run_reports_its_learning_episodes_as_it_goes():
    seen = []
    cfg = default_config("cartpole", "q", physics="equations", episodes=300, max_steps=2000)
    r = run(cfg, 0, 1, progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == r["trials"]  # after each compiled chunk, the total so far
    assert len(seen) >= r["trials"] // 64


@pytest.mark.slow
def test_the_progress_bar_shows_the_running_runs_trials(tmp_path):
    # T = 1 throughout: nearly random actions, so no trial balances and each run lasts
    # its 300,000 trials (~2 s), well past the bar's 0.5 s refresh, however fast the
    # loop (3,000 trials of the default T became too fast to be seen running).
    p = train(
        "cartpole",
        "--method",
        "q",
        "--runs",
        "2",
        "--workers",
        "2",
        "--physics",
        "equations",
        "--integrator",
        "explicit",
        "--episodes",
        "300000",
        "--t0",
        "1",
        "--t-min",
        "1",
        "--t-decay",
        "1",
        "--no-record",
        "--out",
        str(tmp_path),
    )
    assert p.returncode == 0, p.stderr
    assert "trials so far" in p.stderr


def test_cliff_learn_starts_per_run_starts_every_learning_episode_at_one_drawn_cell():
    from bqlmj.kernel import Phase
    from bqlmj.learner import run_rng
    from bqlmj.tasks import cliffwalk

    class Stub:
        rng = run_rng(0, 3)
        calls = []

        def phase(self, kind, n, starts=None, **kw):
            self.calls.append((kind, starts))
            return Phase(np.ones(n, np.int64), np.zeros(n), np.ones(n, bool))

    for reading in ("random", "per-run"):
        stub = Stub()
        stub.calls = []
        cliffwalk.protocol(default_config("cliffwalk", "q", learn_starts=reading), stub)
        (kind, starts), _test = stub.calls
        assert kind == "learn"
        if reading == "random":
            assert starts is None  # each episode from RESET: the run's stream is not drawn from first
        else:
            first = run_rng(0, 3)
            s = np.zeros(2)
            cliffwalk.reset(first, s)
            assert starts.shape == (3000, 2) and (starts == s).all() and int(s[0]) in cliffwalk.START_CELLS
