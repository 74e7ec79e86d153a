"""Sarsa (Rummery & Niranjan 1994): Boltzmann selection, Eq. (2); update Eq. (3),

    Q(s, a) += alpha [r + gamma Q(s', a') - Q(s, a)],

on-policy: a' is chosen before the update (Algorithm 2).

Algorithm 6 (BQSA) chooses a_{t+1} first, as Sarsa does, but writes its forward update as
"according to Eq. (9)", the max update of Q-learning. Both readings run: ``sarsa_forward``
"eq3" (the default, Sarsa's Eq. 3) or "eq9" (max_a' Q(s', a') in place of Q(s', a'), a'
still chosen before the update); "eq9" is accepted for bq-sarsa only."""

from typing import Any, NamedTuple

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import (
    ALPHA,
    GAMMA,
    SCHEDULE,
    Method,
    NoState,
    boltzmann_select,
    no_state,
    row_max,
    scheduled_temperature,
)
from bqlmj.settings import Setting

FORWARD = Setting(
    "sarsa_forward",
    "eq3",
    "CHOICE (bq-sarsa): the forward update of Algorithm 6, Sarsa's Eq. (3), or "
    "Eq. (9) (Q-learning's max) as the algorithm writes it",
    choices=("eq3", "eq9"),
)


class Params(NamedTuple):
    """Eq. (3)'s alpha, gamma, the temperature schedule (as ``common.Scheduled``) and the
    forward update's reading: ``forward_max`` is Eq. (9)'s max in place of Q(s', a')."""

    alpha: float
    gamma: float
    t0: float
    t_decay: float
    t_min: float
    forward_max: bool


def params(cfg: Any) -> Params:
    return Params(cfg.alpha, cfg.gamma, cfg.t0, cfg.t_decay, cfg.t_min, cfg.sarsa_forward == "eq9")


def check(cfg: Any) -> None:
    if cfg.sarsa_forward == "eq9" and not cfg.backward:
        raise ValueError("sarsa_forward eq9 is a reading of Algorithm 6: method bq-sarsa only")


@hot
def update(
    hp: Params, Q: np.ndarray, s: int, a: int, r: float, s2: int, a2: int, terminal: bool, t: int, ms: NoState
) -> float:
    """Eq. (3) (or Eq. (9)'s max with ``forward_max``); the value of a terminal state is 0.
    Returns the TD error."""
    nxt = 0.0 if terminal else (row_max(Q, s2) if hp.forward_max else Q[s2, a2])
    delta = r + hp.gamma * nxt - Q[s, a]
    Q[s, a] += hp.alpha * delta
    return delta


METHOD = Method(
    "sarsa",
    "Sarsa",
    on_policy=True,
    params=params,
    new_state=no_state,
    temperature=scheduled_temperature,
    select=boltzmann_select,
    update=update,
    settings=(ALPHA, GAMMA, *SCHEDULE, FORWARD),
    check=check,
)
