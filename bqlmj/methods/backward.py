"""Backward Q-learning, Section 3 (Eqs. 9-11, Algorithm 6): any method's episode is
recorded as M = {(s_t, a_t, r_t, s_{t+1})} (Eq. 10) and, when it terminates, replayed
from the last transition to the first with Eq. (11):

    Q(s_j, a_j) += alpha_b [r_j + gamma_b max_a Q(s_{j+1}, a) - Q(s_j, a_j)].

It composes with every method: the compiled loop records when its kernel is built
with ``backward`` and calls ``replay`` at the episode's end."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import row_max
from bqlmj.settings import Setting

SETTINGS = (
    Setting("alpha_b", 0.5, "backward learning rate", "Eq. 11", within="(0, 1]"),
    Setting("gamma_b", 0.95, "backward discount", "Eq. 11", within="[0, 1]"),
    Setting(
        "replay_cutoff",
        False,
        "CHOICE: replay also after an episode cut off by its step limit (the paper: not in the mountain car)",
    ),
)


class Memory(NamedTuple):
    """Preallocated record M of Eq. (10): (s_t, a_t, r_t, s_{t+1}), one row per step of an
    episode. Only an episode's last transition can be terminal, so the record needs no flag."""

    s: np.ndarray
    a: np.ndarray
    r: np.ndarray
    s2: np.ndarray


def memory(capacity: int) -> Memory:
    return Memory(
        np.zeros(capacity, np.int64), np.zeros(capacity, np.int64), np.zeros(capacity), np.zeros(capacity, np.int64)
    )


class Replay(NamedTuple):
    alpha_b: float  # Eq. (11)
    gamma_b: float
    cutoff: bool  # CHOICE: also replay an episode cut off by its step limit


def replay_params(cfg: Any) -> Replay:
    return Replay(cfg.alpha_b, cfg.gamma_b, cfg.replay_cutoff)


@hot
def replay(rp: Replay, Q: np.ndarray, M: Memory, n: int, terminated: bool) -> None:
    """Eq. (11) over the episode's n transitions, last to first; with ``terminated`` the
    last one reached a terminal state (its max_a Q(s_{j+1}, a) is 0)."""
    for j in range(n - 1, -1, -1):
        s, a = M.s[j], M.a[j]
        nxt = 0.0 if terminated and j == n - 1 else row_max(Q, M.s2[j])
        Q[s, a] += rp.alpha_b * (M.r[j] + rp.gamma_b * nxt - Q[s, a])
