"""The paper's tasks: one module each, with one ``SPEC`` (a :class:`TaskSpec`), and one registry.

A task module holds everything about its task: the dynamics as compiled functions, the
observation (discretizer), reset, sizes and state names, its protocol and metrics, its
defaults, its MuJoCo mapping and model file, its recorder scene, and its Gymnasium
environment. The rest of the package asks ``get(name)``. Adding a task: its module (with
``SPEC``), its model under ``models/`` if it has MuJoCo physics, its tests, and a line in
``REGISTRY`` (or ``register(SPEC)`` from outside the package).

The package's own modules: ``spec`` (the spec's types, ``Task``, the shared protocol settings),
``registry`` (``get``, ``make``, ``backend``: where names become objects) and ``env`` (the
Gymnasium env the physical tasks share, ``PhysicsEnv``, and the checks of its inputs).
"""

from __future__ import annotations

from bqlmj.tasks.env import PhysicsEnv, as_params, check_render_mode, real_vector, valid_action
from bqlmj.tasks.registry import REGISTRY, backend, get, make, names, own_settings, physics_task, reads, register
from bqlmj.tasks.spec import (
    MAX_EPISODES,
    MAX_STEPS,
    MAX_TEST_STEPS,
    MEANINGS,
    PROTOCOL,
    TEST_MAX_STEPS,
    Defaults,
    MuJoCoMap,
    Physics,
    Presentation,
    Protocol,
    Task,
    TaskSpec,
    TrainDefaults,
)

__all__ = [  # the package's face: the spec types (spec.py), the registry (registry.py), the env (env.py)
    "MAX_EPISODES",
    "MAX_STEPS",
    "MAX_TEST_STEPS",
    "MEANINGS",
    "PROTOCOL",
    "REGISTRY",
    "TEST_MAX_STEPS",
    "Defaults",
    "MuJoCoMap",
    "Physics",
    "PhysicsEnv",
    "Presentation",
    "Protocol",
    "Task",
    "TaskSpec",
    "TrainDefaults",
    "as_params",
    "backend",
    "check_render_mode",
    "get",
    "make",
    "names",
    "own_settings",
    "physics_task",
    "reads",
    "real_vector",
    "register",
    "valid_action",
]
