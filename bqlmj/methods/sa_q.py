"""SA-Q-learning (Guo, Liu & Malec 2004), Algorithm 4: a Metropolis choice between a
random and the greedy action at the scheduled temperature; update Eq. (1)."""

import math

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import (
    ALPHA,
    GAMMA,
    SCHEDULE,
    Method,
    NoState,
    Scheduled,
    greedy,
    no_state,
    scheduled_params,
    scheduled_temperature,
)
from bqlmj.methods.q import update


@hot
def select(
    hp: Scheduled, Q: np.ndarray, s: int, s_prev: int, T: float, ms: NoState, rng: np.random.Generator
) -> tuple[int, float]:
    """Algorithm 4: a_r uniform, a_p greedy; a_r if U < exp((Q(s,a_r) - Q(s,a_p)) / T)."""
    a_r = int(rng.random() * Q.shape[1])
    a_p = greedy(Q[s])
    if rng.random() < math.exp((Q[s, a_r] - Q[s, a_p]) / T):
        return a_r, T
    return a_p, T


METHOD = Method(
    "sa-q",
    "SA-Q-learning",
    on_policy=False,
    params=scheduled_params,
    new_state=no_state,
    temperature=scheduled_temperature,
    select=select,
    update=update,
    settings=(ALPHA, GAMMA, *SCHEDULE),
)
