"""MuJoCo physics for the cart-pole and the mountain car (``physics="mujoco"`` and ``"mujoco-native"``).

The compiled step functions are built from the task's MuJoCo mapping (``TaskSpec.mujoco``:
``set``, ``advance``, ``read``, in the task's module); they call libmujoco's ``mj_forward`` /
``mj_step`` on the model's and data's addresses, and read and write each joint's ``qpos``,
``qvel``, ``qacc`` and each actuator's ``ctrl`` through numpy views of the ``MjData`` memory,
found once by name (``views``) and carried, typed, in an ``MjStep``. The state vector of
the task stays the source of truth: each step writes it into MuJoCo and reads it back.

- ``mujoco``: MuJoCo computes the accelerations (``mj_forward``); the state advances in
  the paper's order. Cart-pole: explicit Euler, Eqs. (13) and (15), the same
  ``explicit_euler`` as the equations backend. Mountain car: ``advance`` of Eq. (12)
  with MuJoCo's acceleration; hinge angle phi = 3x + pi/2, so x'' = phi'' / 3. With
  ``integrator="semi-implicit"`` the cart-pole advances with ``semi_implicit_euler``.
- ``mujoco-native``: ``mj_step`` with the model's integrator (Euler, which in MuJoCo is
  semi-implicit: positions move with the new velocities). Cart-pole: a different
  discrete system than Eqs. (13)-(16). Mountain car: Eq. (12)'s order, except that the
  position moves with the velocity before the paper's clip.

The paper's non-physical rules (failure bounds; the mountain car's velocity clip, left
wall and goal) are applied after MuJoCo by the same functions as for ``equations``.

A physics variant (``bqlmj.variants``) is the variant's model file (or, randomized, the
MJCF drawn for the run) and ``Extras`` at the end of ``p``: ``substeps`` mj_step calls
per control step, force noise added to the first actuator and observation noise for ``sense``, from
the run's own noise stream (``for_run``).

The compiled code holds no address: the model's, the data's and libmujoco's ``mj_forward``
and ``mj_step`` are in ``p`` at run time, so the learning loops that call these steps are
cached on disk like the others. MuJoCo's warnings (and its silent reset of a bad state) are raised
as ``MuJoCoWarning`` by ``check``; nothing is written to ``MUJOCO_LOG.TXT``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import glob
import sys
import os
from pathlib import Path
from typing import NamedTuple

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from bqlmj._jit import cached
from bqlmj.physics import Backend, Joint, true_state, model_path  # noqa: F401 (model_path: where models are)

_LIB = ctypes.CDLL(sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))[0])
# mj_forward and mj_step are called through their addresses, carried in ``p`` at run time
# (slots of ``ptr``): compiled code that holds no address of this process can be cached.
MODEL, DATA, FORWARD, STEP = range(4)
_ADDRESSES = [ctypes.cast(_LIB.mj_forward, ctypes.c_void_p).value, ctypes.cast(_LIB.mj_step, ctypes.c_void_p).value]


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


@cached
@njit
def mj_forward(ptr):
    _call(ptr[FORWARD], ptr[MODEL], ptr[DATA])


@cached
@njit
def mj_step(ptr):
    _call(ptr[STEP], ptr[MODEL], ptr[DATA])


_WARNINGS: list[str] = []
mujoco.set_mju_user_warning(_WARNINGS.append)  # instead of stderr and MUJOCO_LOG.TXT


class MuJoCoWarning(RuntimeError):
    """MuJoCo reported a warning (bad qpos/qvel/qacc, after which it resets the state)."""


def _spec(spec):
    """``spec`` (a ``tasks.TaskSpec``: a name is resolved at the edge, by the caller), which
    must have a MuJoCo model."""
    if isinstance(spec, str):
        raise TypeError(f"pass the task's spec (bqlmj.tasks.get({spec!r})), not its name")
    if spec.mujoco is None:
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
    m = spec.mujoco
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
    try:
        model = mujoco.MjModel.from_xml_string(text) if text is not None else mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise ValueError(f"{where} does not load: {str(e).splitlines()[0]}") from None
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


def variant_model(task, model_file=None, variant: str = "") -> Path:
    """The model file a run reads: ``model_file``, else the variant's, else the task's own."""
    spec = _spec(task)
    if model_file:
        return Path(model_file)
    own = spec.variants[variant].file(spec.name) if variant else None
    return model_path(own or spec.mujoco.model)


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


def model_digest(task, path: str | os.PathLike | None = None, variant: str = "") -> dict:
    """sha256 of every file the model reads and of the model as MuJoCo compiled it (MJB)."""
    import hashlib

    spec = _spec(task)
    path = Path(path) if path is not None else variant_model(spec, None, variant)
    model = load_model(spec, path, model_timestep(spec, variant))
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    files = [f for f in model_files(path) if f.is_file()]
    return {
        "files": {str(f.relative_to(path.parent)): hashlib.sha256(f.read_bytes()).hexdigest() for f in files},
        "compiled": hashlib.sha256(buf.tobytes()).hexdigest(),
    }


def views(spec, data: mujoco.MjData) -> tuple:
    """The task's joints and actuators in ``data``, by name (``MuJoCoMap.joints`` and
    ``.actuators`` filled with views of their slots), whatever order the model declares them in."""
    m = spec.mujoco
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

    params: np.ndarray  # the task's constants (its params' ``as_array()``)
    joints: tuple  # the task's MuJoCoMap.joints, filled by ``views``
    actuators: tuple  # the task's MuJoCoMap.actuators, filled by ``views``
    ptr: np.ndarray  # the model's, the data's, mj_forward's and mj_step's addresses (MODEL, ...)
    extras: Extras


def _mujoco_step(name, set_state, mj, finish):
    """A step named ``name``: the state and action into MuJoCo (and a variant's force noise into
    the first actuator), ``mj`` (``mj_forward`` for physics ``mujoco``; ``mj_step``, ``substeps`` times, for
    ``mujoco-native``), then the task's ``finish(state, joints, params)``: its advance from
    MuJoCo's accelerations, or its read-back of mj_step's state. ``p`` is an ``MjStep``.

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
            mj(p.ptr)
        return finish(state, p.joints, p.params)

    def plain(state, action, p):  # no variant's noise or sub-steps: nothing of Extras is read
        set_state(state, action, p.params, p.joints, p.actuators)
        mj(p.ptr)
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


def step_function(spec, physics: str, integrator: str, variant: bool = False):
    """The compiled step of ``spec`` under ``physics``, made once per process and kept as a
    global of this module (so that a kernel can bind it by name); with ``variant``, the step
    that adds a variant's force noise and sub-steps (``Extras``)."""
    m = _spec(spec).mujoco
    name = "_".join(("step", spec.name, physics, integrator) + (("variant",) if variant else ())).replace("-", "_")
    if name not in globals():
        globals()[name] = (
            _mujoco_step(name, m.set, mj_forward, m.advance[integrator])
            if physics == "mujoco"
            else _mujoco_step(name, m.set, mj_step, m.read)
        )
    return globals()[name]


class MuJoCoBackend(Backend):
    def check(self) -> None:
        """Raise MuJoCoWarning if MuJoCo warned since the last check."""
        data = self.model_data[1]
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
        self.values = np.array([model._address, data._address, *_ADDRESSES], dtype=np.uint64)
        self.__array_interface__ = self.values.__array_interface__


def model_timestep(spec, variant: str = "", params=None) -> float:
    """The model timestep a run needs: the control step, over the variant's sub-steps."""
    dt = getattr(params, "dt", None) or spec.mujoco.timestep
    return dt / spec.variants[variant].substeps if variant else dt


def _extras(spec, v, rng=None) -> Extras:
    n = len(spec.state_names)
    obs_sd = np.array(v.obs_sd if v else (), dtype=np.float64)
    return Extras(
        v.substeps if v else 1,
        float(v.force_sd) if v else 0.0,
        obs_sd,
        np.zeros(n),
        rng if rng is not None else np.random.default_rng(0),
    )


def make(
    spec,
    physics: str,
    params,
    model_file=None,
    integrator: str = "explicit",
    variant: str = "",
    text: str | None = None,
    rng=None,
) -> MuJoCoBackend:
    """The backend of ``spec`` under ``physics``, on ``model_file`` or the physics
    variant's model (``text``: the MJCF itself, a randomized variant's draw); the variant
    has been checked against them by ``tasks.backend``."""
    v = spec.variants[variant] if variant else None
    arr = params.as_array()
    model = load_model(spec, variant_model(spec, model_file, variant), model_timestep(spec, variant, params), text)
    data = mujoco.MjData(model)
    ptr = np.asarray(_Owner(model, data))
    p = MjStep(arr, *views(spec, data), ptr, _extras(spec, v, rng))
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
    return make(spec, physics, params, model_file, integrator, v.name, text, rng)
