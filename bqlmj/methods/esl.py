"""ESL: enhanced Sarsa learning (Derhami et al. 2010): EQL's fuzzy balancer and Eq. (4)'s
learning rate with the Sarsa update, Eq. (3)."""

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import Method, scheduled_temperature
from bqlmj.methods.eql import SETTINGS, Params, State, check, new_state, params, select, update_toward


@hot
def update(
    hp: Params, Q: np.ndarray, s: int, a: int, r: float, s2: int, a2: int, terminal: bool, t: int, ms: State
) -> float:
    """Eq. (3) at Eq. (4)'s alpha."""
    return update_toward(hp, Q, s, a, r, 0.0 if terminal else Q[s2, a2], ms)


METHOD = Method(
    "esl",
    "enhanced Sarsa learning",
    on_policy=True,
    params=params,
    new_state=new_state,
    temperature=scheduled_temperature,
    select=select,
    update=update,
    settings=SETTINGS,
    check=check,
)
