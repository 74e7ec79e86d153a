"""Hand-written cart-pole learners and MuJoCo loops that share no code with bqlmj: the
yardsticks of ``python -m analysis.bench``.

Each is one numba function written for one job, the way one would write it by hand to
be fast: the state in four local scalars, the model's constants as literals (Example 3:
g = 9.8 m/s^2, m_c = 1.0 kg, m_p = 0.1 kg, l = 0.5 m, dt = 0.02 s, failure at |x| > 2.4 m
or |theta| > 12 deg, reward -10 on failure and 0 otherwise), Barto's 162 boxes inline, a
5-action Boltzmann draw, no fault checks, no traces, no generality. They step the
semi-implicit reading of Eqs. (13)-(16) (velocities first, the ``paper-calibrated``
preset's) and write each expression in the same order of operations as the paper's
equations, so that on the same random stream they give bqlmj's trial lengths to the
bit (``bench.py`` checks it on every run it times).

This module imports nothing from bqlmj, and must not: it is what bqlmj is measured
against.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

SIX, ONE, FIFTY, TWELVE = math.radians(6.0), math.radians(1.0), math.radians(50.0), math.radians(12.0)
FOUR = math.radians(4.0)


@njit(inline="always")
def box(x, xd, th, thd):
    """pole.c's get_box."""
    b = 0 if x < -0.8 else (1 if x < 0.8 else 2)
    if xd < -0.5:
        pass
    elif xd < 0.5:
        b += 3
    else:
        b += 6
    if th < -SIX:
        pass
    elif th < -ONE:
        b += 9
    elif th < 0.0:
        b += 18
    elif th < ONE:
        b += 27
    elif th < SIX:
        b += 36
    else:
        b += 45
    if thd < -FIFTY:
        pass
    elif thd < FIFTY:
        b += 54
    else:
        b += 108
    return b


@njit(inline="always")
def boltzmann(Q, s, inv_t, rng):
    """Pr(a) proportional to exp((Q[s, a] - max Q[s]) / T) over 5 actions, one uniform draw;
    a weight under exp(-40) counts as 0."""
    m = Q[s, 0]
    for i in range(1, 5):
        m = max(m, Q[s, i])
    w0 = w1 = w2 = w3 = w4 = 0.0
    last = 0
    z = (Q[s, 0] - m) * inv_t
    if z > -40.0:
        w0, last = math.exp(z), 0
    z = (Q[s, 1] - m) * inv_t
    if z > -40.0:
        w1, last = math.exp(z), 1
    z = (Q[s, 2] - m) * inv_t
    if z > -40.0:
        w2, last = math.exp(z), 2
    z = (Q[s, 3] - m) * inv_t
    if z > -40.0:
        w3, last = math.exp(z), 3
    z = (Q[s, 4] - m) * inv_t
    if z > -40.0:
        w4, last = math.exp(z), 4
    u = rng.random() * ((((w0 + w1) + w2) + w3) + w4)
    acc = w0
    if last > 0 and u < acc:
        return 0
    acc += w1
    if last > 1 and u < acc:
        return 1
    acc += w2
    if last > 2 and u < acc:
        return 2
    acc += w3
    if last > 3 and u < acc:
        return 3
    return last


@njit(inline="always")
def physics(x, xd, th, thd, a):
    """One semi-implicit Euler step of Eqs. (14), (16): (x, xd, th, thd, failed)."""
    force = 5.0 * (a - 2)
    sin, cos = math.sin(th), math.cos(th)
    tacc = ((1.0 + 0.1) * 9.8 * sin - cos * (force + 0.1 * 0.5 * thd * thd * sin)) / (
        (4.0 / 3.0) * (1.0 + 0.1) * 0.5 - 0.1 * 0.5 * cos * cos
    )
    xacc = (force + 0.1 * 0.5 * (thd * thd * sin - tacc * cos)) / (1.0 + 0.1)
    xd += 0.02 * xacc
    x += 0.02 * xd
    thd += 0.02 * tacc
    th += 0.02 * thd
    return x, xd, th, thd, x < -2.4 or x > 2.4 or th < -TWELVE or th > TWELVE


@njit(inline="always")
def start(rng):
    """A trial's start: x ~ U(-0.5, 0.5) m, theta ~ U(-4, 4) deg, velocities 0 (x drawn first)."""
    x = -0.5 + rng.random()
    return x, 0.0, FOUR * (2.0 * rng.random() - 1.0), 0.0


@njit(nogil=True)
def q_learning(Q, rng, T, alpha, gamma, trials, max_steps, lengths):
    """Boltzmann Q-learning (Eq. 1) at temperature T, trials from random starts until one
    balances ``max_steps``. Trial lengths go to ``lengths``; returns the number of trials."""
    inv_t = 1.0 / T
    for k in range(trials):
        x, xd, th, thd = start(rng)
        s = box(x, xd, th, thd)
        a = boltzmann(Q, s, inv_t, rng)
        n, failed = 0, False
        while n < max_steps:
            x, xd, th, thd, failed = physics(x, xd, th, thd, a)
            s2 = box(x, xd, th, thd)
            if failed:
                Q[s, a] += alpha * (-10.0 - Q[s, a])
            else:
                m = Q[s2, 0]
                for i in range(1, 5):
                    m = max(m, Q[s2, i])
                Q[s, a] += alpha * (0.0 + gamma * m - Q[s, a])
            n += 1
            if failed:
                break
            a = boltzmann(Q, s2, inv_t, rng)
            s = s2
        lengths[k] = n
        if not failed:
            return k + 1
    return trials


@njit(nogil=True)
def backward_sarsa(Q, rng, T, alpha, gamma, alpha_b, gamma_b, trials, max_steps, lengths, ms, ma, mr, ms2):
    """Backward Sarsa (Algorithm 6): Sarsa's Eq. (3) on-policy, each trial recorded in
    ``ms, ma, mr, ms2`` (Eq. 10) and, when it fails, replayed last to first by Eq. (11)."""
    inv_t = 1.0 / T
    for k in range(trials):
        x, xd, th, thd = start(rng)
        s = box(x, xd, th, thd)
        a = boltzmann(Q, s, inv_t, rng)
        n, failed = 0, False
        while n < max_steps:
            x, xd, th, thd, failed = physics(x, xd, th, thd, a)
            s2 = box(x, xd, th, thd)
            r = -10.0 if failed else 0.0
            a2 = 0
            if failed:
                Q[s, a] += alpha * (r + gamma * 0.0 - Q[s, a])
            else:
                a2 = boltzmann(Q, s2, inv_t, rng)
                Q[s, a] += alpha * (r + gamma * Q[s2, a2] - Q[s, a])
            ms[n], ma[n], mr[n], ms2[n] = s, a, r, s2
            n += 1
            if failed:
                break
            s, a = s2, a2
        lengths[k] = n
        if not failed:
            return k + 1
        for j in range(n - 1, -1, -1):  # the last transition failed; the others did not
            sj, aj = ms[j], ma[j]
            nxt = 0.0
            if j < n - 1:
                nxt = Q[ms2[j], 0]
                for i in range(1, 5):
                    nxt = max(nxt, Q[ms2[j], i])
            Q[sj, aj] += alpha_b * (mr[j] + gamma_b * nxt - Q[sj, aj])
    return trials


def memory(max_steps: int):
    """The record backward_sarsa takes: (s, a, r, s') arrays of ``max_steps`` rows."""
    return (
        np.zeros(max_steps, np.int64),
        np.zeros(max_steps, np.int64),
        np.zeros(max_steps),
        np.zeros(max_steps, np.int64),
    )


# --- The MuJoCo floor: only the calls a step of a constraint-free model needs -----------------
#
# MuJoCo's own work per step, nothing else: a numba loop that writes a random force into the
# actuator, calls the stages of mj_forward such a model needs (through their addresses, found
# here in libmujoco), and integrates as mj_Euler does for slide and hinge joints without damping
# (velocities first, then positions with the new velocities). ``bare_mj_step`` is the same loop
# around the whole mj_step. Both restart the state at rest when a position passes ``limit``. Both
# run with MuJoCo's timer callback off (``mujoco_timer_off``), as bqlmj's MuJoCo physics does.

FLOOR_STAGES = (
    "mj_kinematics",
    "mj_comPos",
    "mj_makeM",
    "mj_factorM",
    "mj_transmission",
    "mj_fwdVelocity",
    "mj_fwdActuation",
    "mj_fwdAcceleration",
)


def _libmujoco():
    import mujoco

    return ctypes.CDLL(sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))[0])


def mujoco_addresses(names) -> np.ndarray:
    """The addresses of libmujoco's functions ``names`` (int64)."""
    lib = _libmujoco()
    return np.array([ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in names], dtype=np.int64)


def mujoco_timer_off() -> None:
    """MuJoCo's timer callback off: the clock the Python bindings install as mjcb_time is read twice
    by every stage (a profiler's timings, no part of the physics)."""
    ctypes.c_void_p.in_dll(_libmujoco(), "mjcb_time").value = None


@intrinsic
def _c_call(typingctx, fn, m, d):
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])
        return context.get_dummy_value()

    return types.void(fn, m, d), codegen


@njit(nogil=True)
def mujoco_floor(fns, m, d, ctrl, qpos, qvel, qacc_smooth, h, forces, n, limit):
    """n steps of the stages ``fns`` and Euler by hand under random ``forces``."""
    for i in range(n):
        ctrl[0] = forces[i & 1023]
        for k in range(fns.shape[0]):
            _c_call(fns[k], m, d)
        for j in range(qvel.shape[0]):
            qvel[j] += h * qacc_smooth[j]
        for j in range(qpos.shape[0]):
            qpos[j] += h * qvel[j]
        for j in range(qpos.shape[0]):
            if abs(qpos[j]) > limit:
                qpos[:] = 0.0
                qvel[:] = 0.0
                break


@njit(nogil=True)
def bare_mj_step(fn, m, d, ctrl, qpos, qvel, forces, n, limit):
    """n calls of mj_step (at address ``fn``) under random ``forces``."""
    for i in range(n):
        ctrl[0] = forces[i & 1023]
        _c_call(fn, m, d)
        for j in range(qpos.shape[0]):
            if abs(qpos[j]) > limit:
                qpos[:] = 0.0
                qvel[:] = 0.0
                break


@njit(nogil=True)
def mujoco_calls(fns, m, d, ctrl, qpos, qvel, forces, n, limit):
    """n steps of the C calls ``fns`` alone under random ``forces``: MuJoCo integrates (mj_Euler
    among them, or mj_step itself). The floor of the friction-loss cart-pole: the stages,
    ``FRICTION_CALLS``' constraint rows and solve, and mj_Euler, whose damping is implicit."""
    for i in range(n):
        ctrl[0] = forces[i & 1023]
        for k in range(fns.shape[0]):
            _c_call(fns[k], m, d)
        for j in range(qpos.shape[0]):
            if abs(qpos[j]) > limit:
                qpos[:] = 0.0
                qvel[:] = 0.0
                break


# The friction-loss cart-pole's calls: the floor's stages with the constraint rows after mj_factorM
# and the solve after mj_fwdAcceleration (mj_fwdPosition's and mj_forwardSkip's places), then mj_Euler.
FRICTION_CALLS = FLOOR_STAGES[:4] + ("mj_makeConstraint",) + FLOOR_STAGES[4:] + ("mj_fwdConstraint", "mj_Euler")


@njit(nogil=True)
def mujoco_rk4_floor(fns, m, d, ctrl, qpos, qvel, qacc_smooth, h, forces, n, limit, x, f):
    """n steps of classical RK4 for slide and hinge joints by hand around four passes of the
    stages ``fns`` (mj_RungeKutta's tableau: k1 at the state, k2 and k3 at half steps, k4 at a
    whole step, weights 1/6, 1/3, 1/3, 1/6, summed in that order), under random ``forces``.
    ``x`` (4 x 2 nv) and ``f`` (4 x nv) hold the stages' states and accelerations."""
    nv = qvel.shape[0]
    for i in range(n):
        ctrl[0] = forces[i & 1023]
        for s in range(4):
            if s > 0:
                a = 1.0 if s == 3 else 0.5
                for j in range(nv):
                    qpos[j] = x[0, j] + h * (a * x[s - 1, nv + j])
                    qvel[j] = x[0, nv + j] + (a * f[s - 1, j]) * h
            for k in range(fns.shape[0]):
                _c_call(fns[k], m, d)
            for j in range(nv):
                if s == 0:
                    x[0, j] = qpos[j]
                x[s, nv + j] = qvel[j]
                f[s, j] = qacc_smooth[j]
        for j in range(nv):
            dq = x[0, nv + j] * (1.0 / 6.0) + x[1, nv + j] * (1.0 / 3.0) + x[2, nv + j] * (1.0 / 3.0)
            dv = f[0, j] * (1.0 / 6.0) + f[1, j] * (1.0 / 3.0) + f[2, j] * (1.0 / 3.0)
            qvel[j] = x[0, nv + j] + (dv + f[3, j] * (1.0 / 6.0)) * h
            qpos[j] = x[0, j] + h * (dq + x[3, nv + j] * (1.0 / 6.0))
        for j in range(qpos.shape[0]):
            if abs(qpos[j]) > limit:
                qpos[:] = 0.0
                qvel[:] = 0.0
                break


def without_geoms(path: str):
    """The MJCF model at ``path`` compiled without its geoms, cameras and lights (``mujoco.MjSpec``):
    what a floor steps when the geoms are drawn only (masses from ``<inertial>``, no contacts)."""
    import mujoco

    spec = mujoco.MjSpec.from_file(path)
    for element in [*spec.geoms, *spec.cameras, *spec.lights]:
        spec.delete(element)
    return spec.compile()
