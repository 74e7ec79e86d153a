"""The stage planner: how a MuJoCo step advances the data (``Plan``), by the stages of mj_forward a
model needs (``STAGES``) and mj_Euler's step where ``blockers`` finds nothing that needs more, else
MuJoCo's whole mj_forward or mj_step; a stage plan is checked at load, bit for bit, against the
whole call (``plan_for``)."""

from __future__ import annotations

import ctypes
import sys
from typing import NamedTuple

import mujoco
import numpy as np

from bqlmj._jit import hot
from bqlmj.mujoco_backend.capi import DATA, MODEL, _call, addresses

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
    ("mj_factorM", "M's sparse LDL' factor, which mj_fwdAcceleration solves with"),
    ("mj_transmission", "the actuators' moment arms: how ctrl becomes a joint force"),
    ("mj_fwdVelocity", "the bias forces (Coriolis, centrifugal, gravity: mj_rne) and passive ones (damping)"),
    ("mj_fwdActuation", "the actuators' forces from ctrl"),
    ("mj_fwdAcceleration", "qacc_smooth = M^-1 (passive - bias + actuator forces)"),
)

_C = addresses(("mj_forward", "mj_step", "mj_fwdConstraint", "mj_Euler", *(n for n, _ in STAGES)))


class Plan(NamedTuple):
    """How a MuJoCo step advances the data (``MjStep.plan``, chosen at load by ``plan_for``)."""

    calls: np.ndarray  # addresses of ``void f(const mjModel*, mjData*)``, called in order (int64)
    smooth: bool  # then qacc = qacc_smooth: what mj_fwdConstraint does where no constraint exists
    euler: bool  # then mj_Euler's step: qvel += h qacc, qpos += h qvel, time += h (slide and hinge joints, no damping)
    h: float  # the model's timestep
    qpos: np.ndarray  # the data's own arrays (views)
    qvel: np.ndarray
    qacc: np.ndarray
    qacc_smooth: np.ndarray
    time: np.ndarray  # the data's time (``time_slot``)


@hot
def advance_data(plan, ptr):
    """One physics step of the data at ``ptr`` by ``plan``: its C calls, then (``smooth``) qacc
    from qacc_smooth and (``euler``) MuJoCo's Euler integration in mj_Euler's order and
    arithmetic: the velocities first, then the positions with the new velocities."""
    for k in range(plan.calls.shape[0]):
        _call(plan.calls[k], ptr[MODEL], ptr[DATA])
    if plan.smooth:
        for i in range(plan.qacc.shape[0]):
            plan.qacc[i] = plan.qacc_smooth[i]
    if plan.euler:
        h = plan.h
        for i in range(plan.qvel.shape[0]):
            plan.qvel[i] += h * plan.qacc[i]
        for i in range(plan.qpos.shape[0]):
            plan.qpos[i] += h * plan.qvel[i]
        plan.time[0] += h


def blockers(model: mujoco.MjModel, physics: str) -> list[str]:
    """What in ``model`` needs more than ``STAGES`` (a stage they leave out, or an integrator
    other than Euler for ``mujoco-native``): empty when the stages give mj_forward's qacc."""
    off, on, D = model.opt.disableflags, model.opt.enableflags, mujoco.mjtDisableBit
    found = []
    if not off & D.mjDSBL_CONSTRAINT:
        if not off & D.mjDSBL_CONTACT and (model.npair or np.any(model.geom_contype | model.geom_conaffinity)):
            found.append("contacts")
        if model.neq:
            found.append("equality constraints")
        if not off & D.mjDSBL_LIMIT and np.any(model.jnt_limited):
            found.append("joint limits")
        if not off & D.mjDSBL_FRICTIONLOSS and np.any(model.dof_frictionloss > 0):
            found.append("friction loss (a constraint)")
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
    integrator = mujoco.mjtIntegrator(model.opt.integrator)
    if integrator == mujoco.mjtIntegrator.mjINT_DISCRETE or (
        physics == "mujoco-native" and integrator != mujoco.mjtIntegrator.mjINT_EULER
    ):
        found.append(f"integrator {integrator.name.removeprefix('mjINT_')}")
    return found


def _by_hand(model: mujoco.MjModel) -> bool:
    """Whether mj_Euler's step is qvel += h qacc, qpos += h qvel: slide and hinge joints only, no
    activations, no damping (which mj_Euler integrates implicitly)."""
    J = mujoco.mjtJoint
    return (
        all(int(t) in (int(J.mjJNT_SLIDE), int(J.mjJNT_HINGE)) for t in model.jnt_type)
        and model.na == 0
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
    saved, hits = data.time, None
    for sentinel in (1.2345678901234567e89, -2.5e-71):
        data.time = sentinel
        found = set(np.flatnonzero(view == sentinel))
        hits = found if hits is None else hits & found
    data.time = saved
    return view[min(hits) : min(hits) + 1] if len(hits) == 1 else None


def _plan(model, data, physics: str, stages: bool) -> Plan:
    full = "mj_forward" if physics == "mujoco" else "mj_step"
    names = [n for n, _ in STAGES] if stages else [full]
    time = time_slot(data) if stages and physics == "mujoco-native" else None
    by_hand = time is not None and _by_hand(model)
    if stages and physics == "mujoco-native" and not by_hand:
        names += ["mj_fwdConstraint", "mj_Euler"]  # MuJoCo's own Euler (damping, activations, quaternions)
    calls = np.array([_C[n] for n in names], dtype=np.int64)
    views = (data.qpos, data.qvel, data.qacc, data.qacc_smooth, time if time is not None else np.zeros(1))
    return Plan(calls, stages and names[-1] != "mj_Euler", by_hand, model.opt.timestep, *views)


VERIFY_STATES = 64  # random states each stage plan is checked on against MuJoCo's whole step, at load
_SAID: set = set()  # (model, reason) already said in this process


def plan_for(model: mujoco.MjModel, data: mujoco.MjData, physics: str, where: str = "the model") -> Plan:
    """How ``data`` advances under ``physics``: the ``STAGES`` (and, for ``mujoco-native``, mj_Euler's
    step by hand where ``_by_hand``, else MuJoCo's mj_fwdConstraint and mj_Euler) where ``blockers``
    finds nothing, else MuJoCo's whole mj_forward or mj_step. A stage plan is checked at load, bit for
    bit, against the whole call on ``VERIFY_STATES`` random states of a scratch copy; a model it does
    not reproduce takes the whole call too. Either fallback is said once per process."""
    found = blockers(model, physics)
    if not found and not _reproduces(model, physics):
        found = [f"a MuJoCo ({mujoco.__version__}) whose stages differ from its whole step"]
    if found:
        key = (where, physics, tuple(found))
        if key not in _SAID:
            _SAID.add(key)
            full = "mj_forward" if physics == "mujoco" else "mj_step"
            print(
                f"bqlmj: {where} has {', '.join(found)}: physics {physics} calls MuJoCo's whole {full}", file=sys.stderr
            )
    return _plan(model, data, physics, stages=not found)


def _reproduces(model, physics: str) -> bool:
    """Whether the stage plan's step equals the whole call's, bit for bit, on random states."""
    ours, whole = mujoco.MjData(model), mujoco.MjData(model)
    mine, full = _plan(model, ours, physics, True), _plan(model, whole, physics, False)
    rng = np.random.default_rng(0)
    for _ in range(VERIFY_STATES):
        q, v, u = rng.uniform(-1, 1, model.nq), rng.uniform(-1, 1, model.nv), rng.uniform(-1, 1, model.nu)
        for d in (ours, whole):
            d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, u
        advance_data(mine, np.array([model._address, ours._address], np.uint64))
        advance_data(full, np.array([model._address, whole._address], np.uint64))
        fields = ("qacc",) if physics == "mujoco" else ("qpos", "qvel", "qacc", "time")
        if any(not np.array_equal(getattr(ours, f), getattr(whole, f)) for f in fields):
            return False
    return True
