"""Q-learning (Watkins 1989): Boltzmann selection, Eq. (2); update Eq. (1),

    Q(s, a) += alpha [r + gamma max_a' Q(s', a') - Q(s, a)],

off-policy: Q is updated before the next action is chosen (Algorithm 1)."""

from bqlmj._jit import hot
from bqlmj.methods.common import (
    ALPHA,
    GAMMA,
    SCHEDULE,
    Method,
    boltzmann_select,
    no_state,
    row_max,
    scheduled_params,
    scheduled_temperature,
)


@hot
def update(hp, Q, s, a, r, s2, a2, terminal, t, ms):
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
