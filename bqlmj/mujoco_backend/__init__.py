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
loads (and over 10^5-step trajectories in tests/physics/test_stages.py). The compiled code holds no
address: the model's, the data's and libmujoco's functions' are in ``p`` at run time, so the
learning loops that call these steps are cached on disk like the others. MuJoCo's warnings (and
its silent reset of a bad state), and a bad value in the data after a stage plan's step, are raised
as ``MuJoCoWarning`` by ``check``; nothing is written to ``MUJOCO_LOG.TXT``.

The package, one question a module:

- ``capi``: libmujoco's functions by address and the call into them from compiled code, the
  timer callback, MuJoCo's warnings;
- ``mjcf``: the MJCF models: loaded and checked, compiled once per process, their physics-only
  copies (no geoms, cameras or lights: what the steps run on; the model itself is drawn and
  recorded), a variant's file, the files a model reads and the digests;
- ``stages``: the stage planner (``STAGES``, ``Plan``, ``advance_data``, ``blockers``, ``plan_for``);
- ``step``: the compiled step (``views``, ``MjStep``, ``Extras``, ``STEPS``, ``sense``);
- here: the backend assembled from them (``make``, a per-run variant's ``_for_run``) and its
  ``check``.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from bqlmj.mujoco_backend.capi import _WARNINGS, MuJoCoWarning, timer_off
from bqlmj.mujoco_backend.mjcf import BIG_MODEL, load_model, model_digest, model_timestep, physics_only, variant_model
from bqlmj.mujoco_backend.stages import STAGES, plan_for
from bqlmj.mujoco_backend.step import STEPS, Extras, MjStep, sense, step_function, views
from bqlmj.physics import Backend, Engine, model_path, true_state

if TYPE_CHECKING:
    from bqlmj.tasks.spec import TaskSpec
    from bqlmj.variants import Variant

__all__ = [  # what the rest of bqlmj and its tests read here; the parts' other names live in their modules
    "BIG_MODEL",
    "STAGES",
    "STEPS",
    "MuJoCoBackend",
    "MuJoCoWarning",
    "_WARNINGS",
    "load_model",
    "make",
    "model_digest",
    "model_path",
    "model_timestep",
    "physics_only",
    "plan_for",
    "sense",
    "variant_model",
    "views",
]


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


def make(
    spec: TaskSpec,
    physics: Engine,
    params: Any,
    model_file: str | None = None,
    integrator: str = "explicit",
    variant: Variant | None = None,
    text: str | None = None,
    rng: np.random.Generator | None = None,
) -> MuJoCoBackend:
    """The backend of ``spec`` under the ``physics`` engine, on ``model_file`` or the physics
    ``variant``'s model (a ``bqlmj.variants.Variant`` or None; ``text``: the MJCF itself, a
    randomized variant's draw); the variant has been checked against them by ``tasks.backend``."""
    v = variant
    arr = params.constants()
    timer_off()
    path = variant_model(spec, model_file, variant)
    drawn = load_model(spec, path, model_timestep(spec, variant, params), text)
    model = physics_only(drawn, path, text) or drawn
    data = mujoco.MjData(model)
    ptr = np.asarray(_Owner(model, data))
    plan = plan_for(model, data, physics, str(path) if text is None or v is None else v.name)
    p = MjStep(arr, *views(spec, data), ptr, plan, _extras(spec, v, rng))  # type: ignore[call-arg]
    extras = p.extras
    step = step_function(spec, physics, integrator, variant=extras.force_sd > 0.0 or extras.substeps != 1)
    b = MuJoCoBackend(
        spec.name,
        physics,
        step,
        p,
        arr,
        model_data=(model, data),
        drawn=drawn,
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
