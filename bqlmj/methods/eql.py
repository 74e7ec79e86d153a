"""EQL: Q-learning with the adaptive learning rate and fuzzy balancer of Derhami et al.
(2010), Section 2.5. Boltzmann selection at the fuzzy balancer's temperature (Eqs. 5-8),
updated every step; update Eq. (1) at alpha_t = min(c / VN(s_t), alpha_max), Eq. (4)."""

import math
from typing import Any, NamedTuple

import numpy as np

from bqlmj._jit import hot
from bqlmj.methods.common import GAMMA, SCHEDULE, Method, boltzmann, row_max, row_min, scheduled_temperature
from bqlmj.settings import Setting

# Read by eql and esl alike.
SETTINGS = (
    GAMMA,
    Setting("c", 1.0, "CHOICE: c of alpha_t = min(c / VN(s), alpha_max)", "Eq. 4", within="(0, inf)"),
    Setting("alpha_max", 0.9, "CHOICE: alpha_max", "Eq. 4", within="(0, 1]"),
    Setting("nu", 0.9, "weighting factor nu, 0 < nu < 1", "Eq. 7", within="(0, 1)"),
    Setting("t_low", 0.5, "CHOICE: T of the fuzzy consequent Low", "Eq. 8", within="(0, inf)"),
    Setting("t_vlow", 0.05, "CHOICE: T of the fuzzy consequent VLow (below Low's)", "Eq. 8", within="(0, inf)"),
    Setting("qtilde_high", 10.0, 'CHOICE: Q~ at which "Q~ is Low" reaches 0', "Eq. 5", within="(0, inf)"),
    Setting(
        "dv_width", 1.0, "CHOICE: Delta V from -width (fully Neg) to +width (fully Pos)", "Eq. 6", within="(0, inf)"
    ),
    *SCHEDULE,  # a test phase at Boltzmann reads the schedule
)


def check(cfg: Any) -> None:
    if not cfg.t_vlow < cfg.t_low:
        raise ValueError(f"t_vlow must be below t_low, got {cfg.t_vlow!r} >= {cfg.t_low!r}")


class Params(NamedTuple):
    alpha_max: float  # Eq. (4)
    gamma: float
    c: float  # Eq. (4): alpha_t = min(c / VN(s_t), alpha_max)
    nu: float  # Eq. (7) weighting factor, 0 < nu < 1
    log_t_low: float  # fuzzy consequents: log T of "Low" and "VLow"
    log_t_vlow: float
    qtilde_high: float  # Q~ at which "Q~ is Low" reaches 0 (and "High" 1)
    dv_width: float  # Delta V from -dv_width (fully Neg) to +dv_width (fully Pos)
    t0: float  # the schedule: only a test phase at Boltzmann reads it
    t_decay: float
    t_min: float


class State(NamedTuple):
    balancer: np.ndarray  # [E, log T of the last step], Eq. (7)
    visits: np.ndarray  # VN(s), Eq. (4)


def params(cfg: Any) -> Params:
    return Params(
        cfg.alpha_max,
        cfg.gamma,
        cfg.c,
        cfg.nu,
        math.log(cfg.t_low),
        math.log(cfg.t_vlow),
        cfg.qtilde_high,
        cfg.dv_width,
        cfg.t0,
        cfg.t_decay,
        cfg.t_min,
    )


def new_state(hp: Params, n_states: int) -> State:
    """E_0 and log T_{-1} at the fuzzy "Low" level; no visits."""
    return State(np.array([hp.log_t_low, hp.log_t_low]), np.zeros(n_states))


E, LOG_T = 0, 1  # slots of State.balancer


@hot
def fuzzy_log_t(qtilde: float, dv: float, e: float, hp: Params) -> float:
    """The fuzzy balancer's log T (Eq. 8) from Q~ (Eq. 5), Delta V (Eq. 6) and E (Eq. 7).

    Memberships are linear ramps (bqlmj's choice; the paper does not give them):
    "Q~ Low" falls from 1 at Q~ = 0 to 0 at ``qtilde_high``; "Delta V Pos" rises from 0
    at -dv_width to 1 at +dv_width; "E Low" falls from 1 at E = log_t_vlow to 0 at
    E = log_t_low. High, Neg and the other E term are the complements. Firing
    strengths are products; the output is their normalized weighted average of the
    five rules' consequents (only rule 2 says VLow, the rest Low).
    """
    q_low = min(1.0, max(0.0, 1.0 - qtilde / hp.qtilde_high))
    q_high = 1.0 - q_low
    dv_pos = min(1.0, max(0.0, 0.5 + dv / (2.0 * hp.dv_width)))
    dv_neg = 1.0 - dv_pos
    e_low = min(1.0, max(0.0, (hp.log_t_low - e) / (hp.log_t_low - hp.log_t_vlow)))
    e_high = 1.0 - e_low
    w1 = q_low * dv_neg  # rule 1: Q~ Low, dV Neg -> Low
    w2 = q_low * dv_pos * e_low  # rule 2: Q~ Low, dV Pos, E Low -> VLow
    w3 = q_low * dv_pos * e_high  # rule 3: Q~ Low, dV Pos, E High -> Low
    w4 = q_high * dv_neg  # rule 4: Q~ High, dV Neg -> Low
    w5 = q_high * dv_pos  # rule 5: Q~ High, dV Pos -> Low
    total = w1 + w2 + w3 + w4 + w5
    return ((w1 + w3 + w4 + w5) * hp.log_t_low + w2 * hp.log_t_vlow) / total


@hot
def select(
    hp: Params, Q: np.ndarray, s: int, s_prev: int, T: float, ms: State, rng: np.random.Generator
) -> tuple[int, float]:
    """Eq. (2) at the fuzzy balancer's T for state s (s_prev: the state before it);
    advances E (Eq. 7) and log T. The episode's T is not used."""
    b = ms.balancer
    e = hp.nu * b[E] + (1.0 - hp.nu) * b[LOG_T]
    qmax = row_max(Q, s)
    qtilde = qmax - row_min(Q, s)  # Eq. (5)
    dv = qmax - row_max(Q, s_prev)  # Eq. (6)
    log_t = fuzzy_log_t(qtilde, dv, e, hp)
    b[E] = e
    b[LOG_T] = log_t
    T = math.exp(log_t)
    return boltzmann(Q[s], T, rng), T


@hot
def update_toward(hp: Params, Q: np.ndarray, s: int, a: int, r: float, nxt: float, ms: State) -> float:
    """Q(s, a) toward r + gamma nxt at Eq. (4)'s alpha_t = min(c / VN(s), alpha_max), after
    counting this visit of s; returns the TD error."""
    ms.visits[s] += 1.0
    alpha = min(hp.c / ms.visits[s], hp.alpha_max)
    delta = r + hp.gamma * nxt - Q[s, a]
    Q[s, a] += alpha * delta
    return delta


@hot
def update(
    hp: Params, Q: np.ndarray, s: int, a: int, r: float, s2: int, a2: int, terminal: bool, t: int, ms: State
) -> float:
    """Eq. (1) at Eq. (4)'s alpha."""
    return update_toward(hp, Q, s, a, r, 0.0 if terminal else row_max(Q, s2), ms)


METHOD = Method(
    "eql",
    "enhanced Q-learning",
    on_policy=False,
    params=params,
    new_state=new_state,
    temperature=scheduled_temperature,
    select=select,
    update=update,
    settings=SETTINGS,
    check=check,
)
