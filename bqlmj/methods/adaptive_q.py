"""Adaptive Q-learning (Hwang et al. 2004), Algorithm 3: Boltzmann at T(t) = C / t, and
Eq. (1) with alpha, gamma that adapt when max Q(s') leaves the window
(TH_N - k t, TH_P + k t): gamma_t = tanh(t gamma_{t-1}), alpha_t = tanh(beta |delta| / t).
CHOICE: TH_P, TH_N, C, beta, k (the paper gives none)."""

import math
from typing import Any, NamedTuple

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import ALPHA, GAMMA, Method, boltzmann_select, row_max
from bqlmj.settings import Setting

SETTINGS = (
    ALPHA,
    GAMMA,
    Setting("th_p", 1.0, "CHOICE: TH_P", "Algorithm 3", within="finite"),
    Setting("th_n", -1.0, "CHOICE: TH_N (below TH_P)", "Algorithm 3", within="finite"),
    Setting("adaptive_c", 1.0, "CHOICE: C of T(t) = C / t", "Algorithm 3", within="(0, inf)"),
    Setting("beta", 1.0, "CHOICE: beta", "Algorithm 3", within="[1, inf)"),
    Setting("k", 1.0, "CHOICE: k", "Algorithm 3", within="[1, inf)"),
)


def check(cfg: Any) -> None:
    if not cfg.th_n < cfg.th_p:
        raise ValueError(f"th_n must be below th_p, got {cfg.th_n!r} >= {cfg.th_p!r}")


class Params(NamedTuple):
    alpha: float  # alpha_initial
    gamma: float  # gamma_initial
    th_p: float
    th_n: float
    beta: float
    k: float
    adaptive_c: float  # T(t) = C / t


class State(NamedTuple):
    gamma: np.ndarray  # [gamma_{t-1}]


def params(cfg: Any) -> Params:
    return Params(cfg.alpha, cfg.gamma, cfg.th_p, cfg.th_n, cfg.beta, cfg.k, cfg.adaptive_c)


def new_state(hp: Params, n_states: int) -> State:
    return State(np.array([hp.gamma]))


@hot
def temperature(hp: Params, episode: int) -> float:
    """Algorithm 3's T = C / t, with t = episode + 1 the trial number."""
    return hp.adaptive_c / (episode + 1)


@hot
def update(
    hp: Params, Q: np.ndarray, s: int, a: int, r: float, s2: int, a2: int, terminal: bool, t: int, ms: State
) -> float:
    """Algorithm 3's update at episode (trial) t from 1; returns the TD error."""
    nxt = 0.0 if terminal else row_max(Q, s2)
    if hp.th_n - hp.k * t < nxt < hp.th_p + hp.k * t:
        gamma = hp.gamma
        delta = r + gamma * nxt - Q[s, a]
        alpha = hp.alpha
    else:
        gamma = math.tanh(t * ms.gamma[0])
        delta = r + gamma * nxt - Q[s, a]
        alpha = math.tanh(hp.beta * abs(delta) / t)
    ms.gamma[0] = gamma
    Q[s, a] += alpha * delta
    return delta


METHOD = Method(
    "adaptive-q",
    "Adaptive Q-learning",
    on_policy=False,
    params=params,
    new_state=new_state,
    temperature=temperature,
    select=boltzmann_select,
    update=update,
    settings=SETTINGS,
    check=check,
)
