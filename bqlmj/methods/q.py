"""Q-learning (Watkins 1989): Boltzmann selection, Eq. (2); update Eq. (1),

    Q(s, a) += alpha [r + gamma max_a' Q(s', a') - Q(s, a)],

off-policy: Q is updated before the next action is chosen (Algorithm 1)."""

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import (
    ALPHA,
    GAMMA,
    SCHEDULE,
    Method,
    NoState,
    Scheduled,
    boltzmann_select,
    no_state,
    row_max,
    scheduled_params,
    scheduled_temperature,
)


@hot
def update(
    hp: Scheduled, Q: np.ndarray, s: int, a: int, r: float, s2: int, a2: int, terminal: bool, t: int, ms: NoState
) -> float:
    """Eq. (1); the value of a terminal state is 0. Returns the TD error."""
    nxt = 0.0 if terminal else row_max(Q, s2)
    delta = r + hp.gamma * nxt - Q[s, a]
    Q[s, a] += hp.alpha * delta
    return delta


METHOD = Method(
    "q",
    "Q-learning",
    on_policy=False,
    params=scheduled_params,
    new_state=no_state,
    temperature=scheduled_temperature,
    select=boltzmann_select,
    update=update,
    settings=(ALPHA, GAMMA, *SCHEDULE),
)
