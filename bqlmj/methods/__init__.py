"""The tabular methods of Wang, Li & Lin (2013), Sections 2-3: one module each, one registry.

==============  =============================================  ===========================
method          action selection                               update
==============  =============================================  ===========================
``q``           Boltzmann, Eq. (2)                             Q-learning, Eq. (1)
``sarsa``       Boltzmann, Eq. (2)                             Sarsa, Eq. (3)
``adaptive-q``  Boltzmann at T = C/t (Algorithm 3)             Eq. (1), adaptive alpha, gamma
``sa-q``        Metropolis: random vs. greedy (Algorithm 4)    Eq. (1)
``eql``         Boltzmann at the fuzzy balancer's T, Eqs. 5-8  Eq. (1), alpha of Eq. (4)
``esl``         Boltzmann at the fuzzy balancer's T, Eqs. 5-8  Eq. (3), alpha of Eq. (4)
==============  =============================================  ===========================

``bq-<method>`` is any of them with backward Q-learning (``backward.py``, Eqs. 9-11).

A method is a :class:`Method`: the settings it reads (``bqlmj.settings.Setting``: name,
default, range, help, equation), its parameters and per-run state (NamedTuples built from a
``Config``) and three compiled functions with fixed signatures, which the compiled loop
(``bqlmj/_loop.py``) calls:

- ``temperature(hp, episode) -> T`` for learning episode ``episode`` (from 0);
- ``select(hp, Q, s, s_prev, T, ms, rng) -> (action, T used)`` (``ms``: the method's state);
- ``update(hp, Q, s, a, r, s2, a2, terminal, t, ms) -> TD error`` (``t``: the episode from 1).

Off-policy methods update Q and then choose the next action from the updated table
(Algorithm 1); on-policy ones choose a_{t+1} first (Algorithm 2). The value of a
terminal state is 0; greedy choices break ties by the lowest index.

Adding a method: a module defining these and ``METHOD = Method(...)``, and a line in
``REGISTRY`` below (or ``register(METHOD)`` from outside the package). Its settings then reach
the configuration, the command line, the presets and ``summary.json``.
"""

from __future__ import annotations

from bqlmj.methods import adaptive_q, backward, eql, esl, q, sa_q, sarsa
from bqlmj.methods.common import LEARNER, Method
from bqlmj.settings import Setting, union

__all__ = ["Method", "REGISTRY", "PAPER_METHODS", "register", "names", "get", "settings", "readers"]

REGISTRY: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Add a method (and its bq- form) to every registry-driven list: config, train, analysis."""
    if method.name.startswith("bq-") or method.name == "all":
        raise ValueError(f"a method cannot be named {method.name!r}")
    union([settings().values(), method.settings], f" (by method {method.name!r})")
    REGISTRY[method.name] = method
    return method


def settings() -> dict[str, Setting]:
    """Every learner's settings, backward Q-learning's, and every registered method's."""
    return union([LEARNER, backward.SETTINGS, *(m.settings for m in REGISTRY.values())])


def readers(name: str) -> tuple[str, ...] | None:
    """The methods that read setting ``name`` (a base method's own setting: it and its bq- form;
    backward Q-learning's: every bq- method), or None where every method reads it or none owns it
    (the learner's settings, the task's, the run's)."""
    if name in {s.name for s in backward.SETTINGS}:
        return tuple(f"bq-{m}" for m in REGISTRY)
    own = tuple(m for m, method in REGISTRY.items() if name in {s.name for s in method.settings})
    return own + tuple(f"bq-{m}" for m in own) if own else None


for _m in (q, sarsa, adaptive_q, sa_q, eql, esl):
    register(_m.METHOD)

PAPER_METHODS = tuple(REGISTRY)  # the six of the paper, in its order


def names() -> tuple[str, ...]:
    """Every method name: the base methods, then their bq- forms."""
    return tuple(REGISTRY) + tuple(f"bq-{m}" for m in REGISTRY)


def get(name: str) -> tuple[Method, bool]:
    """(base method, backward) of a method name such as ``bq-sarsa``; ValueError if unknown.
    The one reading of the ``bq-`` prefix."""
    base = name.removeprefix("bq-") if isinstance(name, str) else None
    if base not in REGISTRY:
        raise ValueError(f"unknown method {name!r}; choose from {', '.join(names())}")
    return REGISTRY[base], name.startswith("bq-")
