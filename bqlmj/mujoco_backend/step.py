"""The compiled MuJoCo step: the task's state and action into MuJoCo's data through views found by
name, the plan's physics step, the task's read-back; the steps made once per process in ``STEPS``,
the table a kernel binds its step from, and the noisy observation of a variant (``sense``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, NamedTuple

import mujoco
import numpy as np
from numba import njit

from bqlmj._jit import cached
from bqlmj.mujoco_backend.mjcf import _mujoco
from bqlmj.mujoco_backend.stages import Plan, advance_data
from bqlmj.physics import Engine, Joint

if TYPE_CHECKING:
    from bqlmj.tasks.spec import TaskSpec


def views(spec: TaskSpec, data: mujoco.MjData) -> tuple[Any, ...]:
    """The task's joints and actuators in ``data``, by name (``MuJoCoMap.joints`` and
    ``.actuators`` filled with views of their slots), whatever order the model declares them in."""
    m = _mujoco(spec)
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
    joints: tuple[Any, ...]  # the task's MuJoCoMap.joints, filled by ``views``
    actuators: tuple[Any, ...]  # the task's MuJoCoMap.actuators, filled by ``views``
    ptr: np.ndarray  # the model's and the data's addresses (MODEL, DATA)
    plan: Plan  # how the data advances: mj_forward's or mj_step's work (``plan_for``)
    extras: Extras


def _mujoco_step(name: str, set_state: Callable[..., None], finish: Callable[..., tuple[float, bool]]) -> Any:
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
    return njit(_nrt=False)(fn)  # type: ignore[call-overload]  # no reference counts on p's arrays each call (_jit.hot)


@cached
@njit
def sense(state: np.ndarray, p: MjStep) -> np.ndarray:
    """What the learner observes of ``state``: the state itself, or with a variant's
    observation noise (``Extras.obs_sd``) added; the state is not changed."""
    extras = p.extras
    if extras.obs_sd.shape[0] == 0:
        return state
    for i in range(state.shape[0]):
        extras.obs[i] = state[i] + extras.obs_sd[i] * extras.rng.standard_normal()
    return extras.obs


STEPS: dict[str, Any] = {}  # step name -> compiled MuJoCo step: the table a kernel binds its step from (kernel.build)


def step_function(spec: TaskSpec, physics: Engine, integrator: str, variant: bool = False) -> Any:
    """The compiled step of ``spec`` under ``physics``, made once per process and kept in
    ``STEPS`` under its name (so that a kernel can bind it by name); with ``variant``, the step
    that adds a variant's force noise and sub-steps (``Extras``)."""
    m = _mujoco(spec)
    name = "_".join(("step", spec.name, physics.name, integrator) + (("variant",) if variant else ())).replace("-", "_")
    if name not in STEPS:
        STEPS[name] = _mujoco_step(name, m.set, m.read if physics.native else m.advance[integrator])
    return STEPS[name]
