"""A method written outside the package, whole in this one file: epsilon-greedy Q-learning,
with a hyperparameter of its own (``epsilon``).

``methods.register(METHOD)`` is all it takes: the configuration, ``train``'s options and
``--help``, the presets and ``summary.json`` then know ``eps-q``, ``bq-eps-q`` and
``--epsilon`` (tests/architecture/test_layout.py)."""

from typing import NamedTuple

from bqlmj._jit import hot
from bqlmj.methods import Method
from bqlmj.methods.common import ALPHA, GAMMA, greedy, no_state
from bqlmj.methods.q import update  # Eq. (1), reused
from bqlmj.settings import Setting

EPSILON = Setting("epsilon", 0.1, "probability of a uniformly random action", "epsilon-greedy", within="[0, 1]")


class Params(NamedTuple):
    alpha: float
    gamma: float
    epsilon: float


def params(cfg) -> Params:
    return Params(cfg.alpha, cfg.gamma, cfg.epsilon)


@hot
def temperature(hp, episode):
    """The exploration of every episode: epsilon (what the loop records as its T)."""
    return hp.epsilon


@hot
def select(hp, Q, s, s_prev, T, ms, rng):
    """A uniformly random action with probability epsilon, else the greedy one."""
    if rng.random() < hp.epsilon:
        return int(rng.random() * Q.shape[1]), T
    return greedy(Q[s]), T


METHOD = Method(
    "eps-q",
    "epsilon-greedy Q-learning",
    on_policy=False,
    params=params,
    new_state=no_state,
    temperature=temperature,
    select=select,
    update=update,
    settings=(ALPHA, GAMMA, EPSILON),
)
