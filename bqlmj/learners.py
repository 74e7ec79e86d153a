"""Tabular learners of Wang, Li & Lin (2013), Sections 2-3, compiled with numba.

Six base methods differ only in how they pick an action and how they update Q:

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

``bq-<method>`` adds backward Q-learning (Eqs. 9-11, Algorithm 6): the episode's
transitions (s, a, r, s') are recorded (Eq. 10) and, when the episode terminates,
replayed from the last to the first with Eq. (11) at alpha_b, gamma_b.

Order within a step follows the paper's algorithms: off-policy methods update Q
and then choose the next action from the updated table (Algorithm 1); on-policy
methods choose a_{t+1} first and then update (Algorithm 2). The value of a terminal
state is 0. Greedy choices break ties by the lowest action index.

Everything here is a plain numba function; ``run_episode`` is the one step loop that
every task, physics and protocol goes through, with the task's step and observe
functions passed in.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from bqlmj._jit import hot, loop

Q_LEARNING, SARSA, ADAPTIVE_Q, SA_Q, EQL, ESL = range(6)
BASE_METHODS = {"q": Q_LEARNING, "sarsa": SARSA, "adaptive-q": ADAPTIVE_Q, "sa-q": SA_Q,
                "eql": EQL, "esl": ESL}
METHODS = tuple(BASE_METHODS) + tuple(f"bq-{m}" for m in BASE_METHODS)

# Slots of the learner's mutable scalar state ``mem``: the fuzzy balancer's E and log T,
# adaptive-q's gamma_{t-1}, and a numerical fault (code, step) found by run_episode.
MEM_E, MEM_LOGT, MEM_GAMMA, MEM_FAULT, MEM_FAULT_STEP = range(5)
FAULT_STATE, FAULT_Q, FAULT_TEMPERATURE, FAULT_STOPPED = 1, 2, 3, 4
FAULTS = {FAULT_STATE: "state or reward", FAULT_Q: "Q-value", FAULT_TEMPERATURE: "temperature"}
# The stop flag the compiled loops poll (every episode start and every 2**16 steps): set by
# the process's main thread to end a run executing in another thread (the loops release
# the GIL) within milliseconds, whatever the episode's length.
STOP = np.zeros(1, np.int64)
POLL_MASK = 0xFFFF
UNDERFLOW = -40.0  # exp(z) for z below this counts as 0 in Eq. (2) (< 5e-18 relative)


class Hyper(NamedTuple):
    """Resolved hyperparameters of one method, in the form the compiled loop reads."""

    method: int  # one of Q_LEARNING .. ESL
    backward: bool  # backward Q-learning replay at the end of a terminated episode
    alpha: float  # learning rate, Eqs. (1), (3); adaptive-q's alpha_initial
    gamma: float  # discount, Eqs. (1), (3); adaptive-q's gamma_initial
    alpha_b: float  # backward learning rate, Eq. (11)
    gamma_b: float  # backward discount, Eq. (11)
    replay_cutoff: bool  # also replay an episode cut off by its step limit
    c: float  # Eq. (4): alpha_t = min(c / VN(s_t), alpha_max)
    alpha_max: float
    th_p: float  # Algorithm 3: TH_P, TH_N, beta, k
    th_n: float
    beta: float
    k: float
    nu: float  # Eq. (7) weighting factor, 0 < nu < 1
    log_t_low: float  # fuzzy consequents: log T of "Low" and "VLow"
    log_t_vlow: float
    qtilde_high: float  # Q~ at which "Q~ is Low" reaches 0 (and "High" 1)
    dv_width: float  # Delta V from -dv_width (fully Neg) to +dv_width (fully Pos)
    t0: float  # temperature schedule T_k = max(t_min, t0 * t_decay**k), episode k from 0
    t_decay: float
    t_min: float
    adaptive_c: float  # Algorithm 3: T(t) = C / t
    test_boltzmann: bool  # test episodes act with the method's own selection at the final T, not greedily


class Memory(NamedTuple):
    """Preallocated record M of Eq. (10): one row per step of an episode."""

    s: np.ndarray
    a: np.ndarray
    r: np.ndarray
    s2: np.ndarray
    terminal: np.ndarray


def memory(capacity: int) -> Memory:
    return Memory(np.zeros(capacity, np.int64), np.zeros(capacity, np.int64), np.zeros(capacity),
                  np.zeros(capacity, np.int64), np.zeros(capacity, np.bool_))


def new_mem(hp: Hyper) -> np.ndarray:
    """Initial learner scalars: E_0 and log T_{-1} at the fuzzy "Low" level, gamma_0."""
    return np.array([hp.log_t_low, hp.log_t_low, hp.gamma, 0.0, 0.0])


@hot
def temperature(hp, episode):
    """Temperature of episode ``episode`` (from 0): adaptive-q's C / t with t = episode + 1,
    otherwise the schedule max(t_min, t0 * t_decay**episode). eql/esl override it per step."""
    if hp.method == ADAPTIVE_Q:
        return hp.adaptive_c / (episode + 1)
    return max(hp.t_min, hp.t0 * hp.t_decay**episode)


@hot
def greedy(q):
    """argmax_a q[a], ties to the lowest index."""
    best = 0
    for i in range(1, q.shape[0]):
        if q[i] > q[best]:
            best = i
    return best


@hot
def row_max(Q, s):
    """max_a Q[s, a]."""
    best = Q[s, 0]
    for i in range(1, Q.shape[1]):
        best = max(best, Q[s, i])
    return best


@hot
def row_min(Q, s):
    """min_a Q[s, a]."""
    low = Q[s, 0]
    for i in range(1, Q.shape[1]):
        low = min(low, Q[s, i])
    return low


@hot
def boltzmann(q, T, w, rng):
    """Draw an action with Pr(a) = exp(Q(s,a)/T) / sum_k exp(Q(s,k)/T), Eq. (2).

    Computed as exp((Q - max Q)/T) so it cannot overflow; ``w`` is scratch space of
    the size of ``q``; one uniform draw from ``rng`` per call.
    """
    n = q.shape[0]
    qmax = q[0]
    for i in range(1, n):
        qmax = max(qmax, q[i])
    inv_t = 1.0 / T
    total = 0.0
    last = 0
    for i in range(n):
        z = (q[i] - qmax) * inv_t
        if z > UNDERFLOW:
            w[i] = math.exp(z)
            last = i
        else:
            w[i] = 0.0
        total += w[i]
    u = rng.random() * total
    acc = 0.0
    for i in range(last):
        acc += w[i]
        if u < acc:
            return i
    return last


@hot
def fuzzy_log_t(qtilde, dv, e, hp):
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
def fuzzy_temperature(Q, s, s_prev, mem, hp):
    """T for state s from the fuzzy balancer; advances E (Eq. 7) and log T in ``mem``."""
    e = hp.nu * mem[MEM_E] + (1.0 - hp.nu) * mem[MEM_LOGT]
    qmax = row_max(Q, s)
    qtilde = qmax - row_min(Q, s)  # Eq. (5)
    dv = qmax - row_max(Q, s_prev)  # Eq. (6)
    log_t = fuzzy_log_t(qtilde, dv, e, hp)
    mem[MEM_E] = e
    mem[MEM_LOGT] = log_t
    return math.exp(log_t)


@hot
def select(hp, Q, s, s_prev, T, mem, w, rng):
    """(action, temperature used) in state s; s_prev is the state before it."""
    m = hp.method
    if m == SA_Q:  # Algorithm 4: Metropolis choice between a random and the greedy action
        a_r = int(rng.random() * Q.shape[1])
        a_p = greedy(Q[s])
        if rng.random() < math.exp((Q[s, a_r] - Q[s, a_p]) / T):
            return a_r, T
        return a_p, T
    if m == EQL or m == ESL:
        T = fuzzy_temperature(Q, s, s_prev, mem, hp)
    return boltzmann(Q[s], T, w, rng), T


@hot
def on_policy(hp):
    return hp.method == SARSA or hp.method == ESL


@hot
def td_update(hp, Q, s, a, r, s2, a2, terminal, t, mem, VN):
    """One update of Q(s, a) by the method's rule; returns the TD error delta used.

    ``t`` is the episode (trial) number from 1, Algorithm 3's t.
    """
    m = hp.method
    if terminal:
        nxt = 0.0
    elif on_policy(hp):
        nxt = Q[s2, a2]  # Eq. (3)
    else:
        nxt = row_max(Q, s2)  # Eq. (1)
    if m == ADAPTIVE_Q:  # Algorithm 3
        if hp.th_n - hp.k * t < nxt < hp.th_p + hp.k * t:
            gamma = hp.gamma
            delta = r + gamma * nxt - Q[s, a]
            alpha = hp.alpha
        else:
            gamma = math.tanh(t * mem[MEM_GAMMA])
            delta = r + gamma * nxt - Q[s, a]
            alpha = math.tanh(hp.beta * abs(delta) / t)
        mem[MEM_GAMMA] = gamma
    else:
        if m == EQL or m == ESL:  # Eq. (4)
            VN[s] += 1.0
            alpha = min(hp.c / VN[s], hp.alpha_max)
        else:
            alpha = hp.alpha
        delta = r + hp.gamma * nxt - Q[s, a]
    Q[s, a] += alpha * delta
    return delta


@hot
def replay(hp, Q, M, n):
    """Backward Q-learning, Eq. (11): the episode's n transitions, last to first."""
    for j in range(n - 1, -1, -1):
        s, a = M.s[j], M.a[j]
        nxt = 0.0 if M.terminal[j] else row_max(Q, M.s2[j])
        Q[s, a] += hp.alpha_b * (M.r[j] + hp.gamma_b * nxt - Q[s, a])


# Columns of a trace row after the state's own columns.
TR_ACTION, TR_REWARD, TR_TEMP, TR_DELTA, TR_INDEX = range(5)
TRACE_EXTRA = 5


@hot
def finite_state(state, r):
    ok = math.isfinite(r)
    for i in range(state.shape[0]):
        ok = ok and math.isfinite(state[i])
    return ok


@hot
def fault(mem, code, n):
    """Record a numerical fault at step n; the episode and its phase stop."""
    mem[MEM_FAULT] = code
    mem[MEM_FAULT_STEP] = n


@loop
def run_episode(step, observe, state, p, Q, hp, T, t, mem, VN, M, rng, learn, max_steps, trace, w, stop):
    """Run one episode from ``state`` (changed in place); returns (steps, return, terminated).

    ``step(state, action, p) -> (reward, terminated)`` and ``observe(state) -> index``
    are the task's compiled functions. With ``learn`` the method acts and updates
    (and replays, for bq- methods, if the episode terminated -- or was cut off, with
    ``replay_cutoff``); without it nothing changes and the greedy policy acts (or, with
    ``hp.test_boltzmann``, the method's own selection at temperature ``T``).
    Row i of ``trace`` (when it has that many rows) receives the state before step i,
    the action, reward, temperature, TD error and tabular index of that step. ``w`` is
    scratch space of one float per action. A non-finite state, reward, Q-value or
    temperature stops the episode and is recorded in ``mem`` (MEM_FAULT, MEM_FAULT_STEP);
    so does ``stop[0]`` set by another thread (FAULT_STOPPED).
    """
    dim = state.shape[0]
    s = observe(state)
    explore = learn or hp.test_boltzmann
    if explore:
        a, T_used = select(hp, Q, s, s, T, mem, w, rng)
    else:
        a, T_used = greedy(Q[s]), 0.0
    n = 0
    ret = 0.0
    terminal = False
    while n < max_steps:
        if (n & POLL_MASK) == 0 and stop[0] != 0:
            fault(mem, FAULT_STOPPED, n)
            return n, ret, terminal
        if explore and not (T_used > 0.0 and math.isfinite(1.0 / T_used)):
            fault(mem, FAULT_TEMPERATURE, n)
            return n, ret, terminal
        if n < trace.shape[0]:
            for i in range(dim):
                trace[n, i] = state[i]
        r, terminal = step(state, a, p)
        if not finite_state(state, r):
            fault(mem, FAULT_STATE, n)
            return n + 1, ret, terminal
        s2 = observe(state)
        ret += r
        delta = 0.0
        a2, T_next = 0, T_used
        if learn:
            if on_policy(hp):
                if not terminal:
                    a2, T_next = select(hp, Q, s2, s, T, mem, w, rng)
                delta = td_update(hp, Q, s, a, r, s2, a2, terminal, t, mem, VN)
            else:
                delta = td_update(hp, Q, s, a, r, s2, a2, terminal, t, mem, VN)
                if not terminal:
                    a2, T_next = select(hp, Q, s2, s, T, mem, w, rng)
            if not math.isfinite(Q[s, a]):
                fault(mem, FAULT_Q, n)
                return n + 1, ret, terminal
            if hp.backward:
                M.s[n], M.a[n], M.r[n], M.s2[n], M.terminal[n] = s, a, r, s2, terminal
        elif explore:
            if not terminal:
                a2, T_next = select(hp, Q, s2, s, T, mem, w, rng)
        else:
            a2 = greedy(Q[s2])
        if n < trace.shape[0]:
            trace[n, dim + TR_ACTION] = a
            trace[n, dim + TR_REWARD] = r
            trace[n, dim + TR_TEMP] = T_used
            trace[n, dim + TR_DELTA] = delta
            trace[n, dim + TR_INDEX] = s
        n += 1
        if terminal:
            break
        s, a, T_used = s2, a2, T_next
    if learn and hp.backward and (terminal or hp.replay_cutoff):
        replay(hp, Q, M, n)
    return n, ret, terminal


# Stopping rules of run_phase.
ALL_EPISODES, UNTIL_TERMINATIONS, UNTIL_SURVIVAL = range(3)


@loop
def run_phase(step, observe, reset, starts, state, p, Q, hp, mem, VN, M, rng, learn, max_steps,
              ep0, ep1, rule, target, count, steps, returns, terminated, trace, test_t, stop):
    """Episodes ep0 .. ep1-1 of a learning or test phase, compiled end to end.

    Episode k starts from ``starts[k]`` if ``starts`` has rows, else from ``reset(rng,
    state)``; it runs at ``temperature(hp, k)`` (a test phase at ``test_t``) and writes steps[k], returns[k],
    terminated[k]. ``rule`` stops the phase early: UNTIL_TERMINATIONS once ``count``
    (carried in and out) reaches ``target`` terminated episodes (the cliff's 300 goal
    arrivals), UNTIL_SURVIVAL at the first episode that was not terminated (the
    cart-pole's balanced trial). ``trace`` goes to episode ep0 only. Returns (next
    episode, count).
    """
    no_trace = trace[:0]
    w = np.empty(Q.shape[1])
    for k in range(ep0, ep1):
        if starts.shape[0] > 0:
            state[:] = starts[k]
        else:
            reset(rng, state)
        T = temperature(hp, k) if learn else test_t
        n, ret, term = run_episode(step, observe, state, p, Q, hp, T, k + 1, mem, VN, M,
                                   rng, learn, max_steps, trace if k == ep0 else no_trace, w, stop)
        steps[k], returns[k], terminated[k] = n, ret, term
        if mem[MEM_FAULT] != 0.0:
            return k + 1, count
        if term:
            count += 1
        if rule == UNTIL_TERMINATIONS and count >= target:
            return k + 1, count
        if rule == UNTIL_SURVIVAL and not term:
            return k + 1, count
    return ep1, count
