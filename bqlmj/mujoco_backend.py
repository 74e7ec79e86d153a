"""MuJoCo physics for the cart-pole and the mountain car (``physics="mujoco"`` and ``"mujoco-native"``).

The compiled step functions are built from the task's MuJoCo mapping (``Physics.mujoco``:
``set``, ``advance``, ``read``, in the task's module); they advance the data by its ``Plan``
(``plan_for``: the stages of mj_forward that the model needs, ``STAGES``, and mj_Euler's step, or
MuJoCo's whole ``mj_forward`` / ``mj_step`` for a model that needs more), called through
libmujoco's addresses on the model's and data's, and read and write each joint's ``qpos``,
``qvel``, ``qacc`` and each actuator's ``ctrl`` through numpy views of the ``MjData`` memory,
found once by name (``views``) and carried, typed, in an ``MjStep``. The state vector of
the task stays the source of truth: each step writes it into MuJoCo and reads it back.

- ``mujoco``: MuJoCo computes the accelerations (mj_forward's work); the state advances in
  the paper's order. Cart-pole: explicit Euler, Eqs. (13) and (15), the same
  ``explicit_euler`` as the equations backend. Mountain car: ``advance`` of Eq. (12)
  with MuJoCo's acceleration; hinge angle phi = 3x + pi/2, so x'' = phi'' / 3. With
  ``integrator="semi-implicit"`` the cart-pole advances with ``semi_implicit_euler``.
- ``mujoco-native``: mj_step's work with the model's integrator (Euler, which in MuJoCo is
  semi-implicit: positions move with the new velocities). Cart-pole: a different
  discrete system than Eqs. (13)-(16). Mountain car: Eq. (12)'s order, except that the
  position moves with the velocity before the paper's clip.

The paper's non-physical rules (failure bounds; the mountain car's velocity clip, left
wall and goal) are applied after MuJoCo by the same functions as for ``equations``.

A physics variant (``bqlmj.variants``) is the variant's model file (or, randomized, the
MJCF drawn for the run) and ``Extras`` at the end of ``p``: ``substeps`` mj_step calls
per control step, force noise added to the first actuator and observation noise for ``sense``, from
the run's own noise stream (``for_run``).

Either plan gives MuJoCo's bits: a stage plan is checked against the whole call when the model
loads (and over 10^5-step trajectories in tests/test_stages.py). The compiled code holds no
address: the model's, the data's and libmujoco's functions' are in ``p`` at run time, so the
learning loops that call these steps are cached on disk like the others. MuJoCo's warnings (and
its silent reset of a bad state), and a bad value in the data after a stage plan's step, are raised
as ``MuJoCoWarning`` by ``check``; nothing is written to ``MUJOCO_LOG.TXT``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import glob
import sys
import os
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from bqlmj._jit import cached, hot
from bqlmj.physics import Backend, Joint, true_state, model_path  # noqa: F401 (model_path: where models are)

_LIB = ctypes.CDLL(sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))[0])
# The model's and the data's addresses are carried in ``p`` at run time (``MjStep.ptr``), as are the
# C functions' (``Plan.calls``): compiled code that holds no address of this process can be cached.
MODEL, DATA = range(2)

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
# The Python bindings set MuJoCo's timer callback (mjcb_time) to a clock when mujoco is imported;
# every stage then reads the clock twice (TM_START, TM_END) to fill data.timer for a profiler:
# ~20 clock_gettime calls and ~11% of a cart-pole step on this machine kind (perf). bqlmj reads no
# timer, so a MuJoCo backend turns the callback off (``timer_off``): data.timer stays 0.
_TIMER = ctypes.c_void_p.in_dll(_LIB, "mjcb_time")


def timer_off() -> None:
    """No clock in MuJoCo's steps (``mujoco.set_mjcb_time(None)`` puts the bindings' clock back)."""
    _TIMER.value = None


_C = {
    name: ctypes.cast(getattr(_LIB, name), ctypes.c_void_p).value
    for name in ("mj_forward", "mj_step", "mj_fwdConstraint", "mj_Euler", *(n for n, _ in STAGES))
}


if numba.config.DISABLE_JIT:  # plain Python: through ctypes

    def _call(fn, model, data):
        """Call the C function ``void fn(const mjModel*, mjData*)`` at address ``fn``."""
        ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t)(int(fn))(int(model), int(data))
else:

    @intrinsic
    def _call(typingctx, fn, model, data):
        """Call the C function ``void fn(const mjModel*, mjData*)`` at address ``fn``."""

        def codegen(context, builder, signature, args):
            fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
            builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])
            return context.get_dummy_value()

        return types.void(fn, model, data), codegen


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


_WARNINGS: list[str] = []
mujoco.set_mju_user_warning(_WARNINGS.append)  # instead of stderr and MUJOCO_LOG.TXT


class MuJoCoWarning(RuntimeError):
    """MuJoCo reported a warning (bad qpos/qvel/qacc, after which it resets the state)."""


def _spec(spec):
    """``spec`` (a ``tasks.TaskSpec``: a name is resolved at the edge, by the caller), which
    must have a MuJoCo model."""
    if isinstance(spec, str):
        raise TypeError(f"pass the task's spec (bqlmj.tasks.get({spec!r})), not its name")
    if spec.physics.mujoco is None:
        raise ValueError(f"the {spec.name} has no MuJoCo model")
    return spec


BIG_MODEL = 20_000_000  # bytes: a model this large takes seconds to compile, and says so


def load_model(
    task, path: str | os.PathLike | None = None, timestep: float | None = None, text: str | None = None
) -> mujoco.MjModel:
    """The task's MJCF model (``task``: a name or a ``TaskSpec``; ``text``: the MJCF itself,
    instead of a file); ValueError naming the problem if it is missing or unfit
    (``timestep``: the one the task needs, by default its spec's)."""
    spec = _spec(task)
    m = spec.physics.mujoco
    path = Path(path) if path is not None else model_path(m.model)
    where = "MJCF model " + ("text" if text is not None else str(path))
    if text is None and not path.is_file():
        raise ValueError(f"{where} does not exist")
    if text is None and path.stat().st_size > BIG_MODEL:
        print(
            f"bqlmj: loading {where} ({path.stat().st_size / 1e6:.0f} MB): MuJoCo compiles it in every process "
            "that steps it",
            file=sys.stderr,
            flush=True,
        )
    model = _compile(path, text, where)
    for kind, names in m.required.items():
        objtype = getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}")
        for n in names:
            if mujoco.mj_name2id(model, objtype, n) < 0:
                raise ValueError(f"{where} has no {kind} named {n!r}, which the {spec.name} needs")
    if model.nq != len(m.required["joint"]) or model.nu != 1:
        raise ValueError(f"{where} must have exactly the joints {m.required['joint']} and one actuator")
    timestep = m.timestep if timestep is None else timestep
    if model.opt.timestep != timestep:
        raise ValueError(f"{where} has timestep {model.opt.timestep}; the {spec.name} needs {timestep}")
    return model


_MODELS: dict = {}  # what a model was compiled from -> the MjModel: compiled once per process (MjData are per use)


def _compile(path: Path, text: str | None, where: str) -> mujoco.MjModel:
    """The MjModel of an MJCF file (and the files it includes, as they are now) or text, compiled
    once per process: every backend, recording and digest of a sweep shares it (nothing in
    bqlmj writes into a model; each makes its own MjData)."""
    import hashlib

    if text is not None:
        key = ("text", hashlib.sha256(text.encode()).hexdigest())
    else:
        files = [f for f in model_files(path) if f.is_file()]
        key = ("file", str(path.resolve()), tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files))
    model = _MODELS.get(key)
    if model is None:
        try:
            model = (
                mujoco.MjModel.from_xml_string(text) if text is not None else mujoco.MjModel.from_xml_path(str(path))
            )
        except ValueError as e:
            raise ValueError(f"{where} does not load: {str(e).splitlines()[0]}") from None
        _MODELS[key] = model
    return model


def variant_model(task, model_file=None, variant=None) -> Path:
    """The model file a run reads: ``model_file``, else the physics ``variant``'s (a
    ``bqlmj.variants.Variant``, or None), else the task's own."""
    spec = _spec(task)
    if model_file:
        return Path(model_file)
    own = variant.file(spec.name) if variant is not None else None
    return model_path(own or spec.physics.mujoco.model)


def model_files(path: Path) -> list[Path]:
    """The MJCF file and every file it ``<include>``s, recursively (paths as MuJoCo
    resolves them: relative to the main file's folder)."""
    import xml.etree.ElementTree as ET

    root_dir, seen, todo = path.parent, [], [path]
    while todo:
        f = todo.pop(0)
        if f in seen:
            continue
        seen.append(f)
        try:
            tree = ET.parse(f)
        except (ET.ParseError, OSError):
            continue  # MuJoCo has already accepted or rejected the model; hash what can be read
        todo += [root_dir / inc.get("file") for inc in tree.iter("include") if inc.get("file")]
    return seen


def model_digest(task, path: str | os.PathLike | None = None, variant=None) -> dict:
    """sha256 of every file the model reads and of the model as MuJoCo compiled it (MJB)."""
    import hashlib

    spec = _spec(task)
    path = Path(path) if path is not None else variant_model(spec, None, variant)
    model = load_model(spec, path, model_timestep(spec, variant))
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    files = [f for f in model_files(path) if f.is_file()]
    return {
        "files": {os.path.relpath(f, path.parent): hashlib.sha256(f.read_bytes()).hexdigest() for f in files},
        "compiled": hashlib.sha256(buf.tobytes()).hexdigest(),
    }


def views(spec, data: mujoco.MjData) -> tuple:
    """The task's joints and actuators in ``data``, by name (``MuJoCoMap.joints`` and
    ``.actuators`` filled with views of their slots), whatever order the model declares them in."""
    m = spec.physics.mujoco
    slots = (data.joint(n) for n in m.joints._fields)
    joints = m.joints(*(Joint(j.qpos, j.qvel, j.qacc) for j in slots))
    return joints, m.actuators(*(data.actuator(n).ctrl for n in m.actuators._fields))


class Extras(NamedTuple):
    """What a physics variant adds to a MuJoCo step (``bqlmj.variants``), the last item of ``p``."""

    substeps: int  # mj_step calls per control step
    force_sd: float  # std of the noise added to the task's first actuator each step (0: none)
    obs_sd: np.ndarray  # std of the observation noise per state component (empty: none)
    obs: np.ndarray  # scratch: the observed state
    rng: np.random.Generator  # the run's noise stream (variants.noise_rng)


class MjStep(NamedTuple):
    """What a compiled MuJoCo step carries (a MuJoCo backend's ``p``)."""

    params: Any  # the task's constants (its params' ``constants()``, a NamedTuple)
    joints: tuple  # the task's MuJoCoMap.joints, filled by ``views``
    actuators: tuple  # the task's MuJoCoMap.actuators, filled by ``views``
    ptr: np.ndarray  # the model's and the data's addresses (MODEL, DATA)
    plan: Plan  # how the data advances: mj_forward's or mj_step's work (``plan_for``)
    extras: Extras


def _mujoco_step(name, set_state, finish):
    """A step named ``name``: the state and action into MuJoCo (and a variant's force noise into
    the first actuator), the plan's physics step (``advance_data``: mj_forward's work for physics
    ``mujoco``; mj_step's, ``substeps`` times, for ``mujoco-native``), then the task's
    ``finish(state, joints, params)``: its advance from MuJoCo's accelerations, or its read-back
    of mj_step's state. ``p`` is an ``MjStep``.

    The name matters: numba names a function's machine code by its qualified name and a
    counter of the process that compiled it. Every step made here would otherwise be
    ``_mujoco_step.<locals>.step$N``, and two cached kernels compiled in different processes
    could carry the same symbol for different tasks' steps: loaded into one process, the
    second kernel then called the first one's step (a cart-pole run after a mountain-car run
    stepped the mountain car's physics)."""

    def step(state, action, p):
        set_state(state, action, p.params, p.joints, p.actuators)
        extras = p.extras
        if extras.force_sd > 0.0:
            p.actuators[0][0] += extras.force_sd * extras.rng.standard_normal()
        for _ in range(extras.substeps):
            advance_data(p.plan, p.ptr)
        return finish(state, p.joints, p.params)

    def plain(state, action, p):  # no variant's noise or sub-steps: nothing of Extras is read
        set_state(state, action, p.params, p.joints, p.actuators)
        advance_data(p.plan, p.ptr)
        return finish(state, p.joints, p.params)

    fn = step if name.endswith("_variant") else plain
    fn.__name__ = fn.__qualname__ = name
    return njit(_nrt=False)(fn)  # no reference counts on p's arrays each call (see _jit.hot)


@cached
@njit
def sense(state, p):
    """What the learner observes of ``state``: the state itself, or with a variant's
    observation noise (``Extras.obs_sd``) added; the state is not changed."""
    extras = p.extras
    if extras.obs_sd.shape[0] == 0:
        return state
    for i in range(state.shape[0]):
        extras.obs[i] = state[i] + extras.obs_sd[i] * extras.rng.standard_normal()
    return extras.obs


STEPS: dict = {}  # step name -> compiled MuJoCo step: the table a kernel binds its step from (kernel.build)


def step_function(spec, physics: str, integrator: str, variant: bool = False):
    """The compiled step of ``spec`` under ``physics``, made once per process and kept in
    ``STEPS`` under its name (so that a kernel can bind it by name); with ``variant``, the step
    that adds a variant's force noise and sub-steps (``Extras``)."""
    m = _spec(spec).physics.mujoco
    name = "_".join(("step", spec.name, physics, integrator) + (("variant",) if variant else ())).replace("-", "_")
    if name not in STEPS:
        STEPS[name] = _mujoco_step(name, m.set, m.advance[integrator] if physics == "mujoco" else m.read)
    return STEPS[name]


class MuJoCoBackend(Backend):
    def check(self) -> None:
        """Raise MuJoCoWarning if MuJoCo warned since the last check, or if the data holds a bad
        value (NaN, or beyond mjMAXVAL): what mj_step's checkPos, checkVel and checkAcc warn of
        (and reset), which a stage plan does not call."""
        data = self.model_data[1]
        for field in ("qpos", "qvel", "qacc"):
            values = getattr(data, field)
            if not np.all(np.abs(values) <= mujoco.mjMAXVAL):  # NaN compares False
                raise MuJoCoWarning(f"MuJoCo's {field} is bad (NaN, or beyond {mujoco.mjMAXVAL:g}): {values.tolist()}")
        counts = {
            mujoco.mjtWarning(i).name: data.warning[i].number
            for i in range(len(data.warning))
            if data.warning[i].number
        }
        if counts or _WARNINGS:
            messages = "; ".join(dict.fromkeys(_WARNINGS)) or "no message"
            _WARNINGS.clear()
            for i in range(len(data.warning)):
                data.warning[i].number = 0
            raise MuJoCoWarning(f"MuJoCo warned ({', '.join(counts) or 'callback'}): {messages}")


class _Owner:
    """The memory of the address vector ``ptr``, held together with the model and data it
    points into: a numpy view of it (``np.asarray``) keeps them alive, so ``p`` is safe
    to step on however long it outlives the backend that made it."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        self.values = np.array([model._address, data._address], dtype=np.uint64)
        self.__array_interface__ = self.values.__array_interface__


def model_timestep(spec, variant=None, params=None) -> float:
    """The model timestep a run needs: the control step, over the ``variant``'s sub-steps."""
    dt = getattr(params, "dt", None) or spec.physics.mujoco.timestep
    return dt / variant.substeps if variant is not None else dt


def _extras(spec, v, rng=None) -> Extras:
    n = len(spec.physics.state_names)
    obs_sd = np.array(v.obs_sd if v else (), dtype=np.float64)
    return Extras(
        v.substeps if v else 1,
        float(v.force_sd) if v else 0.0,
        obs_sd,
        np.zeros(n),
        rng if rng is not None else np.random.default_rng(0),
    )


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


def make(
    spec,
    physics: str,
    params,
    model_file=None,
    integrator: str = "explicit",
    variant=None,
    text: str | None = None,
    rng=None,
) -> MuJoCoBackend:
    """The backend of ``spec`` under ``physics``, on ``model_file`` or the physics
    ``variant``'s model (a ``bqlmj.variants.Variant`` or None; ``text``: the MJCF itself, a
    randomized variant's draw); the variant has been checked against them by ``tasks.backend``."""
    v = variant
    arr = params.constants()
    timer_off()
    model = load_model(spec, variant_model(spec, model_file, variant), model_timestep(spec, variant, params), text)
    data = mujoco.MjData(model)
    ptr = np.asarray(_Owner(model, data))
    plan = plan_for(model, data, physics, str(variant_model(spec, model_file, variant)) if text is None else v.name)
    p = MjStep(arr, *views(spec, data), ptr, plan, _extras(spec, v, rng))
    extras = p.extras
    step = step_function(spec, physics, integrator, variant=extras.force_sd > 0.0 or extras.substeps != 1)
    b = MuJoCoBackend(
        spec.name,
        physics,
        step,
        p,
        arr,
        model_data=(model, data),
        sense=sense if extras.obs_sd.shape[0] else true_state,
    )
    b.remake = (
        (lambda seed, run: _for_run(b, spec, physics, params, model_file, integrator, v, seed, run))
        if v is not None and v.per_run
        else None
    )
    return b


def _for_run(base, spec, physics, params, model_file, integrator, v, seed: int, run: int) -> MuJoCoBackend:
    """Run ``run``'s own backend of a per-run variant: its noise stream and, if randomized,
    its model drawn from the run's seed (else the model and data of ``base``, which runs
    one at a time share as they share a task's)."""
    from bqlmj import variants

    rng = variants.noise_rng(seed, run)
    if not v.randomize:
        extras = base.p.extras
        p = base.p._replace(extras=extras._replace(obs=np.zeros_like(extras.obs), rng=rng))
        return dataclasses.replace(base, p=p, remake=None)
    text = variants.model_text(spec, v, variants.draw(v, seed, run))
    return make(spec, physics, params, model_file, integrator, v, text, rng)
