"""The stage planner: how a MuJoCo step advances the data (``Plan``), by the stages of mj_forward a
model needs (``STAGES``, with ``CONSTRAINT``'s where the model has constraints that need no
collision) and mj_Euler's or mj_RungeKutta's step where ``blockers`` finds nothing that needs more,
else MuJoCo's whole mj_forward or mj_step; a stage plan is checked at load, bit for bit, against
the whole call (``plan_for``)."""

from __future__ import annotations

import ctypes
import sys
from typing import Any, NamedTuple

import mujoco
import numpy as np
from numba import njit

from bqlmj._jit import hot
from bqlmj.mujoco_backend.capi import DATA, MODEL, _call, addresses
from bqlmj.physics import Engine

# The stages of mj_forward that a step of a model without constraints, tendons, flexes, sensors
# or plugins needs, in MuJoCo's order (mj_forwardSkip), and why each is needed. What they leave
# out: mj_camlight (cameras and lights: drawing only), mj_flex and mj_tendon (none),
# mj_collision, mj_makeConstraint, mj_island, mj_projectConstraint and mj_fwdConstraint (no
# constraint can exist, so qacc = qacc_smooth), sensors and energy (none), and mj_step's
# checkPos, checkVel, checkAcc (the compiled loop checks the state after every step).
STAGES = (
    ("mj_kinematics", "the bodies' frames from qpos"),
    ("mj_comPos", "the centre-of-mass frames, cinert and cdof, which M and the bias forces are built of"),
    ("mj_makeM", "the joint-space inertia M (composite rigid bodies)"),
    ("mj_factorM", "M's sparse LDL' factor, which mj_fwdAcceleration and the constraint solver solve with"),
    ("mj_transmission", "the actuators' moment arms: how ctrl becomes a joint force"),
    ("mj_fwdVelocity", "the bias forces (Coriolis, centrifugal, gravity: mj_rne), passive ones (damping), efc_vel"),
    ("mj_fwdActuation", "the actuators' forces from ctrl"),
    ("mj_fwdAcceleration", "qacc_smooth = M^-1 (passive - bias + actuator forces)"),
)

# What a model with constraints that need no collision (friction loss, joint limits) adds, where
# mj_fwdPosition and mj_forwardSkip call them: the rows after mj_factorM, the solve last.
CONSTRAINT = (
    ("mj_makeConstraint", "the constraint rows (efc_J, efc_D, ...) of friction loss and joint limits"),
    ("mj_fwdConstraint", "qacc: qacc_smooth plus M^-1 J' efc_force, MuJoCo's solver warm-started from the last step"),
)
# mj_fwdPosition's other constraint stages, in a plan only where the check shows the lean plan
# differs from the whole call: islands (the solver then solves each apart) and, for a dual
# solver or exact diagonals, the projection (a no-op for the default Newton solver).
ISLAND = (
    ("mj_island", "the constraint islands, which mj_fwdConstraint solves one at a time"),
    ("mj_projectConstraint", "efc_AR for a dual solver (PGS) or exact diagonals"),
)

# mj_RungeKutta's tableau for N = 4 (engine_forward.c: RK4_A, RK4_B; C = the rows' sums).
RK4_A = np.array([[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 1.0]])
RK4_B = np.array([1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0])
RK4_C = RK4_A.sum(axis=1)  # mj_RungeKutta's C: each stage's time offset, in steps

_C = addresses(("mj_forward", "mj_step", "mj_Euler", *(n for n, _ in STAGES + CONSTRAINT + ISLAND)))


class Plan(NamedTuple):
    """How a MuJoCo step advances the data (``MjStep.plan``, chosen at load by ``plan_for``)."""

    calls: np.ndarray  # addresses of ``void f(const mjModel*, mjData*)``, called in order (int64)
    smooth: bool  # then qacc = qacc_smooth: what mj_fwdConstraint does where no constraint exists
    euler: bool  # then mj_Euler's step: qvel += h qacc, qpos += h qvel, time += h (slide and hinge joints, no damping)
    rk4: bool  # then mj_RungeKutta's (N = 4): three more passes of the calls and the tableau's sums
    h: float  # the model's timestep
    qpos: np.ndarray  # the data's own arrays (views)
    qvel: np.ndarray
    qacc: np.ndarray
    qacc_smooth: np.ndarray
    time: np.ndarray  # the data's time (``time_slot``)
    X: np.ndarray  # RK4's scratch (empty otherwise): the four stages' (qpos, qvel), rows of nq + nv
    F: np.ndarray  # ... their accelerations, rows of nv
    dX: np.ndarray  # ... the tableau's sum of (qvel, qacc), 2 nv


@njit(inline="always", _nrt=False)  # type: ignore[call-overload]
def _forward(plan, ptr):
    """mj_forward's work by the plan: its C calls, then (``smooth``) qacc from qacc_smooth."""
    for k in range(plan.calls.shape[0]):
        _call(plan.calls[k], ptr[MODEL], ptr[DATA])
    if plan.smooth:
        for i in range(plan.qacc.shape[0]):
            plan.qacc[i] = plan.qacc_smooth[i]


@njit(inline="always", _nrt=False)  # type: ignore[call-overload]
def _tableau_sum(plan, weights, n):
    """dX = sum over the first ``n`` stages j of weights[j] (qvel_j, qacc_j), in mju_addToScl's order."""
    X, F, dX, nq, nv = plan.X, plan.F, plan.dX, plan.qpos.shape[0], plan.qvel.shape[0]
    for k in range(2 * nv):
        dX[k] = 0.0
    for j in range(n):
        for k in range(nv):
            dX[k] += X[j, nq + k] * weights[j]
        for k in range(nv):
            dX[nv + k] += F[j, k] * weights[j]


@njit(inline="always", _nrt=False)  # type: ignore[call-overload]
def _runge_kutta(plan, ptr):
    """mj_RungeKutta(m, d, 4) after mj_forward for slide and hinge joints (qpos advances as qvel
    does) without activations or constraints, in its order and arithmetic: stage i starts at
    X_0 + h sum_j A_ij (qvel_j, qacc_j) at time t + C_i h, and the step at X_0 + h sum_j B_j
    (qvel_j, qacc_j). qacc is left as MuJoCo's mj_step leaves it: the B-weighted acceleration."""
    X, F, dX, qpos, qvel, h = plan.X, plan.F, plan.dX, plan.qpos, plan.qvel, plan.h
    nq, nv, t0 = qpos.shape[0], qvel.shape[0], plan.time[0]
    for k in range(nq):
        X[0, k] = qpos[k]
    for k in range(nv):
        X[0, nq + k] = qvel[k]
        F[0, k] = plan.qacc[k]
    for i in range(1, 4):
        _tableau_sum(plan, RK4_A[i - 1], i)
        for k in range(nq):
            X[i, k] = X[0, k]
            X[i, k] += h * dX[k]  # mj_integratePos
        for k in range(nv):
            X[i, nq + k] = X[0, nq + k]
            X[i, nq + k] += dX[nv + k] * h  # mju_addToScl
        for k in range(nq):
            qpos[k] = X[i, k]
        for k in range(nv):
            qvel[k] = X[i, nq + k]
        plan.time[0] = t0 + RK4_C[i - 1] * h
        _forward(plan, ptr)
        for k in range(nv):
            F[i, k] = plan.qacc[k]
    _tableau_sum(plan, RK4_B, 4)
    plan.time[0] = t0
    for k in range(nq):
        qpos[k] = X[0, k]
    for k in range(nv):
        qvel[k] = X[0, nq + k]
    for k in range(nv):  # mj_advance: the velocities, then the positions with dX's, then the time
        qvel[k] += dX[nv + k] * h
    for k in range(nq):
        qpos[k] += h * dX[k]
    plan.time[0] += h
    for k in range(nv):
        plan.qacc[k] = dX[nv + k]


@hot
def advance_data(plan, ptr):
    """One physics step of the data at ``ptr`` by ``plan``: mj_forward's work (``_forward``), then
    (``euler``) MuJoCo's Euler integration in mj_Euler's order and arithmetic: the velocities
    first, then the positions with the new velocities; or (``rk4``) mj_RungeKutta's."""
    _forward(plan, ptr)
    if plan.rk4:
        _runge_kutta(plan, ptr)
    elif plan.euler:
        h = plan.h
        for i in range(plan.qvel.shape[0]):
            plan.qvel[i] += h * plan.qacc[i]
        for i in range(plan.qpos.shape[0]):
            plan.qpos[i] += h * plan.qvel[i]
        plan.time[0] += h


def constrained(model: mujoco.MjModel) -> bool:
    """Whether ``model`` can have constraint rows that need no collision: friction loss or joint limits."""
    off, D = model.opt.disableflags, mujoco.mjtDisableBit
    if off & D.mjDSBL_CONSTRAINT:
        return False
    friction = not off & D.mjDSBL_FRICTIONLOSS and np.any(model.dof_frictionloss > 0)
    return bool(friction or (not off & D.mjDSBL_LIMIT and np.any(model.jnt_limited)))


def can_collide(model: mujoco.MjModel) -> bool:
    """Whether contacts are on and a pair or a geom of ``model`` can collide."""
    off = model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    return bool(not off and (model.npair or np.any(model.geom_contype | model.geom_conaffinity)))


def blockers(model: mujoco.MjModel, physics: Engine) -> list[str]:
    """What in ``model`` needs more than ``STAGES`` and ``CONSTRAINT`` (a stage they leave out, or
    an integrator other than Euler and RK4 for ``mujoco-native``): empty when a stage plan can
    give the whole call's step."""
    off, on, D = model.opt.disableflags, model.opt.enableflags, mujoco.mjtDisableBit
    found = []
    if not off & D.mjDSBL_CONSTRAINT:
        if can_collide(model):
            found.append("contacts")
        if model.neq:
            found.append("equality constraints")
    for n, what in ((model.ntendon, "tendons"), (model.nflex, "flexes"), (model.nsensor, "sensors")):
        if n:
            found.append(what)
    if model.nplugin or model.nhistory:
        found.append("plugins or delays")
    if on & mujoco.mjtEnableBit.mjENBL_SLEEP:
        found.append("sleeping")
    callbacks = ("control", "passive", "act_dyn", "act_gain", "act_bias")
    if any(getattr(mujoco, f"get_mjcb_{c}")() is not None for c in callbacks):
        found.append("a MuJoCo callback")
    Integ = mujoco.mjtIntegrator
    integrator = Integ(model.opt.integrator)
    name = integrator.name.removeprefix("mjINT_")
    if integrator == Integ.mjINT_DISCRETE or (
        physics.native and integrator not in (Integ.mjINT_EULER, Integ.mjINT_RK4)
    ):
        found.append(f"integrator {name}")
    elif physics.native and integrator == Integ.mjINT_RK4 and (constrained(model) or not _slide_hinge(model)):
        found.append(f"integrator {name} with constraints, activations or ball and free joints")
    return found


def _slide_hinge(model: mujoco.MjModel) -> bool:
    """Whether every joint is a slide or a hinge (qpos advances as qvel does) and no actuator has an activation."""
    J = mujoco.mjtJoint
    return all(int(t) in (int(J.mjJNT_SLIDE), int(J.mjJNT_HINGE)) for t in model.jnt_type) and model.na == 0


def _by_hand(model: mujoco.MjModel) -> bool:
    """Whether mj_Euler's step is qvel += h qacc, qpos += h qvel: slide and hinge joints only, no
    activations, no damping (which mj_Euler integrates implicitly), no constraints (whose solver
    starts from the qacc that mj_Euler keeps)."""
    return bool(
        _slide_hinge(model)
        and not constrained(model)
        and not np.any(model.dof_damping)
        and not np.any(model.dof_dampingpoly)
        and np.all(model.jnt_actuatorid == -1)
    )


def time_slot(data: mujoco.MjData) -> np.ndarray | None:
    """``data.time`` as a view of its slot in the mjData struct (the bindings give it as a number), or
    None: the one double that follows two sentinel values written to it, among the struct's words
    before its pointer to qpos (a scan that stays inside the struct)."""
    target, words = data.qpos.ctypes.data, None
    raw = (ctypes.c_uint64 * 1).from_address
    for n in range(1 << 16):
        if raw(data._address + 8 * n)[0] == target:
            words = n
            break
    if not words:
        return None
    view = np.ctypeslib.as_array((ctypes.c_double * words).from_address(data._address))
    saved, hits = data.time, set(range(words))
    for sentinel in (1.2345678901234567e89, -2.5e-71):
        data.time = sentinel
        hits &= set(np.flatnonzero(view == sentinel).tolist())
    data.time = saved
    return view[min(hits) : min(hits) + 1] if len(hits) == 1 else None


def _plan(model, data, physics: Engine, stages: bool, island: bool = False) -> Plan:
    """The stage plan of ``model`` (with ``ISLAND``'s stages where ``island``), or with ``stages``
    false the whole mj_forward or mj_step."""
    full = "mj_step" if physics.native else "mj_forward"
    names = [full]
    native = stages and physics.native
    rk4 = native and model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    time = time_slot(data) if native else None
    if stages:
        names = [n for n, _ in STAGES]
        if constrained(model):
            names[4:4] = [CONSTRAINT[0][0]] + ([n for n, _ in ISLAND] if island else [])
            names.append(CONSTRAINT[1][0])
        if rk4 and time is None:
            names = [full]
    by_hand = time is not None and not rk4 and _by_hand(model)
    if native and not rk4 and not by_hand:  # MuJoCo's own Euler (damping, activations, constraints' warm start)
        names += [n for n in ("mj_fwdConstraint", "mj_Euler") if n not in names]
    calls = np.array([_C[n] for n in names], dtype=np.int64)
    rk4 = rk4 and names[0] != full
    nq, nv = model.nq, model.nv
    scratch = (
        (np.zeros((4, nq + nv)), np.zeros((4, nv)), np.zeros(2 * nv))
        if rk4
        else (np.zeros((0, 0)),) * 2 + (np.zeros(0),)
    )
    views = (data.qpos, data.qvel, data.qacc, data.qacc_smooth, time if time is not None else np.zeros(1))
    smooth = names[0] != full and "mj_fwdConstraint" not in names
    return Plan(calls, smooth, by_hand, rk4, model.opt.timestep, *views, *scratch)


VERIFY_STATES = 64  # random states each stage plan is checked on against MuJoCo's whole step, at load
_SAID: set[Any] = set()  # (model, reason) already said in this process


def plan_for(model: mujoco.MjModel, data: mujoco.MjData, physics: Engine, where: str = "the model") -> Plan:
    """How ``data`` advances under ``physics``: the ``STAGES`` (with ``CONSTRAINT``'s for a model
    with friction loss or joint limits, and ``ISLAND``'s too if the plan without them differs) and,
    for ``mujoco-native``, mj_Euler's step by hand where ``_by_hand``, mj_RungeKutta's by hand for
    RK4, else MuJoCo's mj_fwdConstraint and mj_Euler, where ``blockers`` finds nothing; else
    MuJoCo's whole mj_forward or mj_step. A stage plan is checked at load, bit for bit, against the
    whole call on ``VERIFY_STATES`` random states of a scratch copy; a model it does not reproduce
    takes the whole call too. Either fallback is said once per process."""
    found, island = blockers(model, physics), False
    if not found and not _reproduces(model, physics, island):
        island = constrained(model)
        if not island or not _reproduces(model, physics, island):
            found = [f"a MuJoCo ({mujoco.__version__}) whose stages differ from its whole step"]
    if found:
        key = (where, physics.name, tuple(found))
        if key not in _SAID:
            _SAID.add(key)
            full = "mj_step" if physics.native else "mj_forward"
            print(
                f"bqlmj: {where} has {', '.join(found)}: physics {physics.name} calls MuJoCo's whole {full}",
                file=sys.stderr,
            )
    return _plan(model, data, physics, stages=not found, island=island)


def steps_agree(a: tuple[Any, ...], b: tuple[Any, ...], fields: tuple[Any, ...], states: int = VERIFY_STATES) -> bool:
    """Whether two sides, each ``(data, step)`` (``step()`` advances its data once), agree bit for bit
    on ``fields`` after a step from each of ``states`` random states (qpos, qvel, ctrl in [-1, 1],
    seed 0), both sides set alike before every step."""
    (da, step_a), (db, step_b) = a, b
    rng = np.random.default_rng(0)
    for _ in range(states):
        q, v, u = rng.uniform(-1, 1, da.qpos.size), rng.uniform(-1, 1, da.qvel.size), rng.uniform(-1, 1, da.ctrl.size)
        for d in (da, db):
            d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, u
        step_a(), step_b()
        if any(not np.array_equal(getattr(da, f), getattr(db, f)) for f in fields):
            return False
    return True


def _reproduces(model, physics: Engine, island: bool) -> bool:
    """Whether the stage plan's step equals the whole call's, bit for bit, on random states."""
    ours, whole = mujoco.MjData(model), mujoco.MjData(model)
    mine, full = _plan(model, ours, physics, True, island), _plan(model, whole, physics, False)
    ptrs = [np.array([model._address, d._address], np.uint64) for d in (ours, whole)]
    fields = ("qpos", "qvel", "qacc", "time") if physics.native else ("qacc",)
    return steps_agree(
        (ours, lambda: advance_data(mine, ptrs[0])), (whole, lambda: advance_data(full, ptrs[1])), fields
    )
