"""Each update rule and action selection against hand-computed values."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from numba import njit

from bqlmj import methods
from bqlmj.config import default_config
from bqlmj.kernel import UNTIL_TERMINATIONS
from bqlmj.methods.backward import Memory, Replay, replay
from bqlmj.methods.common import boltzmann
from bqlmj.methods.eql import fuzzy_log_t
from bqlmj.learner import Learner, Task


def hyper(method, **kw):
    """The method and its parameters with the constants these hand computations use (the
    uncalibrated preset: TH_P 1, TH_N -1, beta 1, k 1, c 1)."""
    cfg = default_config("cliffwalk", method, preset="uncalibrated", **kw)
    m, _ = methods.get(method)
    return m, m.params(cfg)


def table():
    Q = np.zeros((3, 2))
    Q[1] = [2.0, 5.0]
    return Q


def update(method, s=0, a=1, r=-1.0, s2=1, a2=0, terminal=False, t=1, Q=None, **kw):
    m, hp = hyper(method, **kw)
    Q = table() if Q is None else Q
    ms = m.new_state(hp, 3)
    delta = m.update(hp, Q, s, a, r, s2, a2, terminal, t, ms)
    return Q, delta, ms


def test_q_learning_eq1():
    Q, delta, _ = update("q")  # alpha 0.9, gamma 0.95: target -1 + 0.95 * max(2, 5)
    assert delta == pytest.approx(3.75)
    assert Q[0, 1] == pytest.approx(0.9 * 3.75)


def test_sarsa_eq3_uses_the_next_action():
    Q, delta, _ = update("sarsa", a2=0)  # alpha 0.5: target -1 + 0.95 * Q(s', a'=0) = 0.9
    assert delta == pytest.approx(0.9)
    assert Q[0, 1] == pytest.approx(0.45)


@pytest.mark.parametrize("method", ["q", "sarsa", "eql", "esl", "sa-q"])
def test_terminal_state_has_value_zero(method):
    _, delta, _ = update(method, r=10.0, terminal=True)
    assert delta == pytest.approx(10.0)


def test_eql_adaptive_learning_rate_eq4():
    m, hp = hyper("eql", c=1.0, alpha_max=0.9)
    Q, ms = np.zeros((3, 2)), m.new_state(hp, 3)
    alphas = []
    for _ in range(4):
        before = Q[0, 0]
        m.update(hp, Q, 0, 0, 1.0, 2, 0, True, 1, ms)
        alphas.append((Q[0, 0] - before) / (1.0 - before))
    assert alphas == pytest.approx([0.9, 1 / 2, 1 / 3, 1 / 4])  # min(c / VN(s), alpha_max)
    assert ms.visits[0] == 4


def test_adaptive_q_algorithm3_both_branches():
    # Inside the window TH_N - k t < max Q(s') < TH_P + k t (-2 < 1 < 2 at t = 1): alpha, gamma initial.
    Q = np.zeros((3, 2))
    Q[1] = [0.5, 1.0]
    Q, delta, ms = update("adaptive-q", Q=Q)
    assert delta == pytest.approx(-1 + 0.95 * 1.0) and Q[0, 1] == pytest.approx(0.9 * delta)
    assert ms.gamma[0] == 0.95
    # Outside (max Q(s') = 5): gamma_t = tanh(t gamma_{t-1}), alpha_t = tanh(beta |delta| / t).
    Q, delta, ms = update("adaptive-q")
    g = math.tanh(1 * 0.95)
    assert delta == pytest.approx(-1 + g * 5.0)
    assert Q[0, 1] == pytest.approx(math.tanh(abs(delta)) * delta)
    assert ms.gamma[0] == pytest.approx(g)
    # At t = 3 the window is (-4, 4) and 5 is still outside: alpha = tanh(|delta| / 3).
    Q, delta, ms = update("adaptive-q", t=3)
    assert Q[0, 1] == pytest.approx(math.tanh(abs(delta) / 3) * delta)


def test_backward_replay_eq11_runs_last_to_first():
    cfg = default_config("cliffwalk", "bq-q")
    rp = Replay(cfg.alpha_b, cfg.gamma_b, False)  # alpha_b 0.5, gamma_b 0.95
    Q = np.zeros((3, 2))
    M = Memory(np.array([0, 1, 2]), np.array([1, 0, 1]), np.array([-1.0, -1.0, 10.0]), np.array([1, 2, 2]))
    replay(rp, Q, M, 3, True)
    assert Q[2, 1] == pytest.approx(5.0)  # j = 3: 0.5 * 10
    assert Q[1, 0] == pytest.approx(0.5 * (-1 + 0.95 * 5.0))  # j = 2 sees the updated Q(s3)
    assert Q[0, 1] == pytest.approx(0.5 * (-1 + 0.95 * 1.875))  # j = 1
    # Forward order would have given Q[0, 1] = -0.5: the order is what makes it backward.
    for terminated, last in ((True, 5.0), (False, 0.5 * (10.0 + 0.95 * 4.0))):
        Q = np.zeros((3, 2))
        Q[2, 0] = 4.0  # max_a Q(s_3, a): bootstrapped only when the episode was cut off
        replay(rp, Q, M, 3, terminated)
        assert Q[2, 1] == pytest.approx(last), terminated


def test_boltzmann_frequencies_match_eq2():
    q = np.array([0.0, 0.5, 1.0, -1.0, 2.0])
    T = 0.7
    rng = np.random.default_rng(11)
    n = 40_000
    for k, bound in ((5, 18.47), (4, 16.27), (3, 13.82), (2, 10.83)):  # chi-square, k - 1 dof, p = 0.001
        counts = np.bincount([boltzmann(q[:k], T, rng) for _ in range(n)], minlength=k)
        p = np.exp(q[:k] / T) / np.exp(q[:k] / T).sum()
        chi2 = float(((counts - n * p) ** 2 / (n * p)).sum())
        assert chi2 < bound, k
    with pytest.raises(ValueError, match="at most 5 actions"):
        boltzmann(np.zeros(6), T, rng)


def test_boltzmann_cannot_overflow():
    rng = np.random.default_rng(0)
    assert {boltzmann(np.array([1e3, 0.0, -1e3]), 1e-4, rng) for _ in range(100)} == {0}
    assert {boltzmann(np.array([1e300, 1e300, -1e300]), 1e-3, rng) for _ in range(200)} == {0, 1}


def test_sa_q_metropolis_choice():
    m, hp = hyper("sa-q")
    Q = np.array([[1.0, 0.0]])
    rng, ms = np.random.default_rng(5), m.new_state(hp, 1)
    n = 20_000
    picks = np.array([m.select(hp, Q, 0, 0, 1.0, ms, rng)[0] for _ in range(n)])
    # a_p = 0 (greedy); a_r = 1 with prob 1/2 and is kept with prob exp((0 - 1) / T).
    p = 0.5 * math.exp(-1.0)
    assert abs(picks.mean() - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_fuzzy_balancer_outputs():
    _, hp = hyper("eql", t_low=0.5, t_vlow=0.05, qtilde_high=10.0, dv_width=1.0)
    low, vlow = math.log(0.5), math.log(0.05)
    assert fuzzy_log_t(0.0, 1.0, vlow, hp) == pytest.approx(vlow)  # rule 2 alone fires
    assert fuzzy_log_t(10.0, 1.0, vlow, hp) == pytest.approx(low)  # Q~ High: rule 5
    assert fuzzy_log_t(0.0, -1.0, vlow, hp) == pytest.approx(low)  # Delta V Neg: rule 1
    assert fuzzy_log_t(0.0, 1.0, low, hp) == pytest.approx(low)  # E High: rule 3
    # Halfway on all three inputs rule 2 fires at 0.5^3.
    assert fuzzy_log_t(5.0, 0.0, (low + vlow) / 2, hp) == pytest.approx(0.875 * low + 0.125 * vlow)


# --- Q-learning converges to Q* on a chain MDP ------------------------------------------

N_CHAIN = 5


@njit
def chain_step(state, action, p):
    s = int(state[0])
    if action == 1 and s == N_CHAIN - 1:
        return 1.0, True
    state[0] = min(N_CHAIN - 1, s + 1) if action == 1 else max(0, s - 1)
    return 0.0, False


@njit
def chain_observe(state):
    return int(state[0])


@njit
def chain_reset(rng, state):
    state[0] = int(rng.random() * N_CHAIN)


def q_star(gamma):
    Q = np.zeros((N_CHAIN, 2))
    for _ in range(500):  # value iteration
        V = Q.max(axis=1)
        for s in range(N_CHAIN):
            Q[s, 0] = gamma * V[max(0, s - 1)]
            Q[s, 1] = 1.0 if s == N_CHAIN - 1 else gamma * V[s + 1]
    return Q


@pytest.mark.parametrize("method", ["q", "bq-q"])
def test_q_learning_converges_to_q_star(method):
    cfg = default_config(
        "cliffwalk",
        method,
        alpha=0.5,
        gamma=0.9,
        alpha_b=0.5,
        gamma_b=0.9,
        t0=5.0,
        t_decay=1.0,
        t_min=5.0,
        max_steps=1000,
    )
    task = Task("chain", chain_step, np.zeros(1), chain_observe, chain_reset, N_CHAIN, 2, 1)
    learner = Learner(cfg, task, np.random.default_rng(3))
    learner.phase("learn", 3000, rule=UNTIL_TERMINATIONS, target=3000)
    np.testing.assert_allclose(learner.Q, q_star(0.9), atol=1e-9)


# --- the compiled loop equals the same code run as plain Python -------------------------

REFERENCE = """
import json, sys
from bqlmj.config import default_config
from bqlmj.learner import run
cases = json.loads(sys.argv[1])
out = []
for task, method, kw in cases:
    r = run(default_config(task, method, **kw), 1, 42)
    r.pop("time_s")
    out.append(r)
print(json.dumps(out))
"""
CASES = [
    ("cliffwalk", "bq-sarsa", {"episodes": 40}),
    ("cliffwalk", "esl", {"episodes": 30}),
    ("cliffwalk", "adaptive-q", {"episodes": 30}),
    ("mountaincar", "bq-sa-q", {"episodes": 6, "test_episodes": 3}),
    ("mountaincar", "eql", {"episodes": 4, "test_episodes": 2}),
    ("cartpole", "bq-q", {"episodes": 25, "max_steps": 3000}),
    ("cartpole", "sarsa", {"episodes": 25, "max_steps": 3000}),
]


@pytest.mark.slow
def test_compiled_equals_pure_python_reference():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    pure = subprocess.run(
        [sys.executable, "-c", REFERENCE, json.dumps(CASES)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    compiled = subprocess.run(
        [sys.executable, "-c", REFERENCE, json.dumps(CASES)], capture_output=True, text=True, timeout=600, check=True
    )
    assert json.loads(pure.stdout) == json.loads(compiled.stdout)
