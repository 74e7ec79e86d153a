"""ESL: enhanced Sarsa learning (Derhami et al. 2010): EQL's fuzzy balancer and Eq. (4)'s
learning rate with the Sarsa update, Eq. (3)."""

from bqlmj._jit import hot
from bqlmj.methods import Method
from bqlmj.methods.common import scheduled_temperature
from bqlmj.methods.eql import new_state, params, select, visit_alpha


@hot
def update(hp, Q, s, a, r, s2, a2, terminal, t, ms):
    """Eq. (3) at Eq. (4)'s alpha; returns the TD error."""
    nxt = 0.0 if terminal else Q[s2, a2]
    alpha = visit_alpha(hp, ms, s)
    delta = r + hp.gamma * nxt - Q[s, a]
    Q[s, a] += alpha * delta
    return delta


METHOD = Method("esl", "enhanced Sarsa learning", on_policy=True, params=params, new_state=new_state,
                temperature=scheduled_temperature, select=select, update=update)
