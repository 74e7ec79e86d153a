"""Sarsa (Rummery & Niranjan 1994): Boltzmann selection, Eq. (2); update Eq. (3),

    Q(s, a) += alpha [r + gamma Q(s', a') - Q(s, a)],

on-policy: a' is chosen before the update (Algorithm 2)."""

from bqlmj._jit import hot
from bqlmj.methods import Method
from bqlmj.methods.common import boltzmann_select, no_state, scheduled_params, scheduled_temperature


@hot
def update(hp, Q, s, a, r, s2, a2, terminal, t, ms):
    """Eq. (3); the value of a terminal state is 0. Returns the TD error."""
    nxt = 0.0 if terminal else Q[s2, a2]
    delta = r + hp.gamma * nxt - Q[s, a]
    Q[s, a] += hp.alpha * delta
    return delta


METHOD = Method("sarsa", "Sarsa", on_policy=True, params=scheduled_params, new_state=no_state,
                temperature=scheduled_temperature, select=boltzmann_select, update=update)
