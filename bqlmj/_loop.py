# The compiled learning loop, as a template: bqlmj.kernel.build() copies this file with its
# BINDINGS line replaced by one that binds, for one (task step, method, backward) combination,
#
#   STEP(state, action, p) -> (reward, terminated)   the task's dynamics under one physics
#   OBSERVE(state) -> tabular index                   the task's discretizer
#   SENSE(state, p) -> observed state                 the state, or with a physics variant's noise
#   RESET(rng, state)                                 a random start, in place
#   TEMPERATURE, SELECT, UPDATE, ON_POLICY            the method (bqlmj.methods)
#   BACKWARD                                          backward Q-learning's replay (Eq. 11)
#   DIM                                               the task's state dimension (a constant,
#                                                     so the loops over the state unroll)
#   JIT                                               numba.njit, cached on disk when it can be
#
# so that numba compiles each combination with direct calls and caches it by that copy's
# path. Line k of every copy is line k of this file: a traceback or a numba error that names
# a line of a kernel in the cache names this file's line. It is never imported as it stands.
import math

from bqlmj.kernel import (
    FAULT,
    FAULT_Q,
    FAULT_STATE,
    FAULT_STOPPED,
    FAULT_TEMPERATURE,
    POLL_MASK,
    TR_ACTION,
    TR_DELTA,
    TR_INDEX,
    TR_REWARD,
    TR_TEMP,
    fault,
    finite_state,
    phase_over,
)
from bqlmj.methods.backward import replay
from bqlmj.methods.common import greedy

STEP = OBSERVE = SENSE = RESET = TEMPERATURE = SELECT = UPDATE = ON_POLICY = BACKWARD = DIM = JIT = None  # BINDINGS


@JIT  # type: ignore[misc]  # bound by the kernel builder (BINDINGS)
def run_episode(run, rng, p, ph, T, t, trace):
    """Run one episode from ``run.state`` (changed in place), drawing from ``rng``; returns
    (steps, return, terminated).

    With ``ph.learn`` the method acts and updates (and, BACKWARD, records the episode and
    replays it if it terminated -- or was cut off, with ``run.replay.cutoff``); without it
    nothing changes and the greedy policy acts (or, with ``ph.explore``, the method's own
    selection at temperature ``T``). Row i of ``trace`` (when it has that many rows)
    receives the state before step i, then the action, reward, temperature, TD error
    and tabular index of that step (``kernel.TR_*``). A non-finite state, reward, Q-value or
    temperature stops the episode and is recorded in ``run.status`` (FAULT and its step);
    so does ``run.stop[0]`` set by another thread (FAULT_STOPPED).
    """
    state, Q, hp, ms, M = run.state, run.Q, run.hp, run.ms, run.M
    learn, explore = ph.learn, ph.explore
    s = OBSERVE(SENSE(state, p))
    if explore:
        a, T_used = SELECT(hp, Q, s, s, T, ms, rng)
    else:
        a, T_used = greedy(Q[s]), 0.0
    n = 0
    ret = 0.0
    terminal = False
    while n < ph.max_steps:
        if (n & POLL_MASK) == 0 and run.stop[0] != 0:
            fault(run.status, FAULT_STOPPED, n)
            return n, ret, terminal
        if explore and not (T_used > 0.0 and math.isfinite(1.0 / T_used)):
            fault(run.status, FAULT_TEMPERATURE, n)
            return n, ret, terminal
        if n < trace.shape[0]:
            for i in range(DIM):
                trace[n, i] = state[i]
        r, terminal = STEP(state, a, p)
        if not finite_state(state, r, DIM):
            fault(run.status, FAULT_STATE, n)
            return n + 1, ret, terminal
        s2 = OBSERVE(SENSE(state, p))
        ret += r
        delta = 0.0
        a2, T_next = 0, T_used
        if learn:
            if ON_POLICY:  # Algorithm 2: choose a_{t+1}, then update
                if not terminal:
                    a2, T_next = SELECT(hp, Q, s2, s, T, ms, rng)
                delta = UPDATE(hp, Q, s, a, r, s2, a2, terminal, t, ms)
            else:  # Algorithm 1: update, then choose from the updated table
                delta = UPDATE(hp, Q, s, a, r, s2, a2, terminal, t, ms)
                if not terminal:
                    a2, T_next = SELECT(hp, Q, s2, s, T, ms, rng)
            if not math.isfinite(Q[s, a]):
                fault(run.status, FAULT_Q, n)
                return n + 1, ret, terminal
            if BACKWARD:  # Eq. 10
                M.s[n], M.a[n], M.r[n], M.s2[n] = s, a, r, s2
        elif explore:
            if not terminal:
                a2, T_next = SELECT(hp, Q, s2, s, T, ms, rng)
        else:
            a2 = greedy(Q[s2])
        if n < trace.shape[0]:
            trace[n, DIM + TR_ACTION] = a
            trace[n, DIM + TR_REWARD] = r
            trace[n, DIM + TR_TEMP] = T_used
            trace[n, DIM + TR_DELTA] = delta
            trace[n, DIM + TR_INDEX] = s
        n += 1
        if terminal:
            break
        s, a, T_used = s2, a2, T_next
    if BACKWARD and learn and (terminal or run.replay.cutoff):
        replay(run.replay, Q, M, n, terminal)
    return n, ret, terminal


@JIT  # type: ignore[misc]  # bound by the kernel builder (BINDINGS)
def run_phase(run, rng, p, ph, starts, ep0, ep1, count, out, trace):
    """Episodes ep0 .. ep1-1 of a learning or test phase ``ph`` (a ``kernel.PhaseSpec``).

    Episode k starts from ``starts[k]`` if ``starts`` has rows, else from RESET; it runs at
    TEMPERATURE(hp, k) (a test phase at ``ph.test_t``) and writes out.steps[k],
    out.returns[k], out.terminated[k]; ``count`` (carried in and out) counts terminated
    episodes. ``trace`` goes to episode ep0 only. Returns (next episode, count, whether
    the phase is over: its stopping rule ``kernel.phase_over`` or a fault ended it).
    """
    if run.state.shape[0] != DIM:
        raise ValueError("run.state does not have the DIM entries this kernel was built for")
    no_trace = trace[:0]
    for k in range(ep0, ep1):
        if starts.shape[0] > 0:
            run.state[:] = starts[k]
        else:
            RESET(rng, run.state)
        T = TEMPERATURE(run.hp, k) if ph.learn else ph.test_t
        n, ret, term = run_episode(run, rng, p, ph, T, k + 1, trace if k == ep0 else no_trace)
        out.steps[k], out.returns[k], out.terminated[k] = n, ret, term
        if run.status[FAULT] != 0:
            return k + 1, count, True
        if term:
            count += 1
        if phase_over(ph, count, term):
            return k + 1, count, True
    return ep1, count, False
