"""Physics backends: who computes a task's dynamics.

- ``equations``: the closed-form equations of the paper (Eq. 12; Eqs. 13-16).
- ``mujoco``: MuJoCo computes the accelerations from ``models/*.xml``; the state then
  advances in the paper's own integration order, so results equal ``equations`` to
  rounding.
- ``mujoco-native``: MuJoCo's own ``mj_step`` with the model's integrator.

A backend is a compiled step function ``step_fn(state, action, p) -> (reward,
terminated)`` and the argument ``p`` it takes; the compiled learning loop and the
Gymnasium environments both call it. The task's non-physical rules (failure bounds,
the mountain car's clips, wall and goal) are part of every step function. A backend also
says what the learner observes of the state (``sense(state, p)``: the state itself, or
with a physics variant's observation noise) and, for a variant whose physics differs
per run (noise streams, randomized parameters), makes each run's own (``for_run``).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np
from numba import njit

from bqlmj._jit import cached


@dataclass(frozen=True)
class Engine:
    """A physics choice by what it does, so that no code compares its name: ``mujoco``, MuJoCo
    computes the dynamics from a model (a model is loaded; model files and variants apply);
    ``native``, MuJoCo's own mj_step advances the state with the model's integrator (else the
    state advances in the paper's order from MuJoCo's accelerations, or by the equations)."""

    name: str
    mujoco: bool
    native: bool

    def integrator(self, integrators: tuple[str, ...]) -> str | None:
        """The integrator a task must read under this physics, if it fixes it: mj_step
        integrates semi-implicitly (velocities first), so natively a task that offers that
        reading (the cart-pole) reads it. None: the configuration's own choice."""
        return "semi-implicit" if self.native and "semi-implicit" in integrators else None


ENGINES = {
    e.name: e
    for e in (Engine("equations", False, False), Engine("mujoco", True, False), Engine("mujoco-native", True, True))
}
PHYSICS = tuple(ENGINES)


def engine(name: str) -> Engine:
    """The physics named ``name``; ValueError naming the choices."""
    try:
        return ENGINES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown physics {name!r}; choose from {', '.join(PHYSICS)}") from None


@cached
@njit
def true_state(state: np.ndarray, p: Any) -> np.ndarray:
    """What the learner observes without observation noise: the state itself."""
    return state


class Joint(NamedTuple):
    """A hinge or slide joint's slots of MuJoCo's MjData, found by the joint's name: views of
    length 1 (``tasks.MuJoCoMap.joints``)."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray


@dataclass
class Backend:
    task: str
    engine: Engine
    step_fn: Callable[..., Any]  # numba dispatcher: (state, action, p) -> (reward, terminated)
    p: Any  # what step_fn takes as its third argument
    params: Any  # the task's constants, its params' ``constants()`` (a NamedTuple read by name)
    model_data: Any = None  # MuJoCo's (model, data) (p owns them too): check() reads the data's warnings
    drawn: Any = (
        None  # the MjModel that render() and the recorder draw (MuJoCo physics: model_data's may have no geoms)
    )
    sense: Callable[..., Any] = true_state  # (state, p) -> what the learner observes
    remake: Callable[[int, int], Backend] | None = None  # (seed, run) -> that run's own backend, for a per-run variant

    def for_run(self, seed: int, run: int) -> "Backend":
        """The backend run ``run`` of seed ``seed`` steps on: this one, or a per-run variant's own."""
        return self if self.remake is None else self.remake(seed, run)

    def step(self, state: np.ndarray, action: int) -> tuple[float, bool]:
        out = self.step_fn(state, action, self.p)
        self.check()
        return out

    def check(self) -> None:
        """Raise if the physics reported a fault since the last check (MuJoCo's warnings)."""


def model_path(name: str) -> Path:
    """Path of ``models/<name>``: installed with the package, or in a source checkout."""
    try:
        p = resources.files("bqlmj.models") / name
        if p.is_file():
            return Path(str(p))
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[1] / "models" / name
