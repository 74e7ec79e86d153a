"""What the methods share: greedy and Boltzmann choice (Eq. 2), row extremes, the
temperature schedule, and the parameters of the scheduled methods."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import numpy as np
from numba import njit

from bqlmj._jit import hot
from bqlmj.settings import Setting


@dataclass(frozen=True)
class Method:
    """A method: its parameters and per-run state (NamedTuples built from a ``Config``) and
    its three compiled functions (``bqlmj.methods`` gives their signatures)."""

    name: str
    title: str
    on_policy: bool
    params: Callable[[Any], Any]  # Config -> the method's parameters (a NamedTuple)
    new_state: Callable[[Any, int], Any]  # (params, n_states) -> the method's per-run state (a NamedTuple)
    temperature: Callable[..., float]
    select: Callable[..., tuple[int, float]]
    update: Callable[..., float]
    settings: tuple[Setting, ...] = ()  # the Settings its params read (bqlmj.settings), beyond every learner's
    check: Callable[[Any], None] | None = None  # (cfg) -> None: ValueError if its settings do not go together


# What every learner reads (the table's start, how a test phase acts), and the settings the
# methods share, each declared once here and listed by the methods that read it.
LEARNER = (
    Setting("q_init", 0.0, "CHOICE: initial value of every Q(s, a)", within="finite"),
    Setting(
        "test_policy",
        "greedy",
        "CHOICE: how test episodes act: greedy, or boltzmann (the method's own "
        "selection at the last learning episode's temperature, no updates)",
        choices=("greedy", "boltzmann"),
    ),
)
ALPHA = Setting("alpha", 0.5, "learning rate; adaptive-q's initial alpha", "Eqs. 1, 3", within="(0, 1]")
GAMMA = Setting("gamma", 0.95, "discount; adaptive-q's initial gamma", "Eqs. 1, 3", within="[0, 1]")
# CHOICE: the "temperature-dropping criterion", T_k = max(t_min, t0 * t_decay**k) for episode
# (trial) k = 0, 1, ...
SCHEDULE = (
    Setting(
        "t0", 1.0, "CHOICE: temperature of the first episode, T_k = max(t_min, t0 * t_decay**k)", within="(0, inf)"
    ),
    Setting("t_decay", 0.98, "CHOICE: temperature decay per episode (1: constant)", within="(0, 1]"),
    Setting("t_min", 0.01, "CHOICE: temperature floor", within="(0, inf)"),
)


UNDERFLOW = -40.0  # exp(z) for z below this counts as 0 in Eq. (2) (< 5e-18 relative)


class NoState(NamedTuple):
    """The per-run state of a method that keeps none besides Q."""


def no_state(hp: Any, n_states: int) -> NoState:
    return NoState()


class Scheduled(NamedTuple):
    """alpha, gamma of Eq. (1) or (3) and the temperature schedule
    T_k = max(t_min, t0 * t_decay**k) for episode k from 0 (CHOICE: the paper's
    "temperature-dropping criterion" is not given)."""

    alpha: float
    gamma: float
    t0: float
    t_decay: float
    t_min: float


def scheduled_params(cfg: Any) -> Scheduled:
    return Scheduled(cfg.alpha, cfg.gamma, cfg.t0, cfg.t_decay, cfg.t_min)


@hot
def scheduled_temperature(hp: Scheduled, episode: int) -> float:
    """T of episode ``episode`` (from 0): max(t_min, t0 * t_decay**episode)."""
    return max(hp.t_min, hp.t0 * hp.t_decay**episode)


@hot
def greedy(q: np.ndarray) -> int:
    """argmax_a q[a], ties to the lowest index."""
    best = 0
    for i in range(1, q.shape[0]):
        if q[i] > q[best]:
            best = i
    return best


@hot
def row_max(Q: np.ndarray, s: int) -> float:
    """max_a Q[s, a]."""
    best = Q[s, 0]
    for i in range(1, Q.shape[1]):
        best = max(best, Q[s, i])
    return best


@hot
def row_min(Q: np.ndarray, s: int) -> float:
    """min_a Q[s, a]."""
    low = Q[s, 0]
    for i in range(1, Q.shape[1]):
        low = min(low, Q[s, i])
    return low


MAX_ACTIONS = 5  # the most actions Eq. (2)'s draw takes (the tasks have 2 to 5)
_TOO_MANY_ACTIONS = f"Eq. (2)'s draw takes at most {MAX_ACTIONS} actions"


@njit(inline="always", _nrt=False)  # type: ignore[call-overload]  # _nrt: numba's own, untyped
def _boltzmann(q, T, rng, n):
    # The weights are five locals, written out, not an array or a helper's tuples: so the
    # compiler keeps them in registers, and with n a constant the guards fold away (a scratch
    # array made a cart-pole step 0.72x of analysis/bench/yardsticks.py's). The zeros past n change
    # no bit of the sum. One uniform, drawn first.
    r = rng.random()
    qmax = q[0]
    for i in range(1, n):
        qmax = max(qmax, q[i])
    inv_t = 1.0 / T
    w0 = w1 = w2 = w3 = w4 = 0.0
    last = 0  # the last action with a weight
    z = (q[0] - qmax) * inv_t
    if z > UNDERFLOW:
        w0 = math.exp(z)
    if n > 1:
        z = (q[1] - qmax) * inv_t
        if z > UNDERFLOW:
            w1, last = math.exp(z), 1
    if n > 2:
        z = (q[2] - qmax) * inv_t
        if z > UNDERFLOW:
            w2, last = math.exp(z), 2
    if n > 3:
        z = (q[3] - qmax) * inv_t
        if z > UNDERFLOW:
            w3, last = math.exp(z), 3
    if n > 4:
        z = (q[4] - qmax) * inv_t
        if z > UNDERFLOW:
            w4, last = math.exp(z), 4
    u = r * ((((w0 + w1) + w2) + w3) + w4)
    acc = w0  # the first action, before the last, whose cumulative weight passes u
    if last > 0 and u < acc:
        return 0
    acc += w1
    if last > 1 and u < acc:
        return 1
    acc += w2
    if last > 2 and u < acc:
        return 2
    acc += w3
    if last > 3 and u < acc:
        return 3
    return last


@hot
def boltzmann(q: np.ndarray, T: float, rng: np.random.Generator) -> int:
    """Draw an action with Pr(a) = exp(Q(s,a)/T) / sum_k exp(Q(s,k)/T), Eq. (2), for up to
    ``MAX_ACTIONS`` actions.

    Computed as exp((Q - max Q)/T) so it cannot overflow; one uniform draw from ``rng`` per
    call. The action counts 3, 4 and 5 reach the one body as constants, so that its loops
    unroll and its guards fold away.
    """
    n = q.shape[0]
    if n == 5:
        return _boltzmann(q, T, rng, 5)
    if n == 4:
        return _boltzmann(q, T, rng, 4)
    if n == 3:
        return _boltzmann(q, T, rng, 3)
    if n > MAX_ACTIONS:
        raise ValueError(_TOO_MANY_ACTIONS)
    return _boltzmann(q, T, rng, n)


@hot
def boltzmann_select(
    hp: Any, Q: np.ndarray, s: int, s_prev: int, T: float, ms: Any, rng: np.random.Generator
) -> tuple[int, float]:
    """Eq. (2) at the episode's temperature T: (action, T)."""
    return boltzmann(Q[s], T, rng), T
