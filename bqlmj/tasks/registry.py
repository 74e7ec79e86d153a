"""The registry of tasks: a task's spec by its name, its compiled functions under the settings it
reads, and its physics backend: the edge where a task's, a physics' and a variant's names become
objects."""

from __future__ import annotations

import functools
import importlib
import inspect
from typing import TYPE_CHECKING, Any, Callable

from bqlmj.settings import Setting
from bqlmj.tasks.spec import Task, TaskSpec

if TYPE_CHECKING:
    import numpy as np

    from bqlmj.physics import Backend
    from bqlmj.variants import Variant


REGISTRY: dict[str, Any] = {
    "cliffwalk": "bqlmj.tasks.cliffwalk",
    "mountaincar": "bqlmj.tasks.mountaincar",
    "cartpole": "bqlmj.tasks.cartpole",
}


def get(name: str) -> TaskSpec:
    """The task's spec; ValueError if there is no such task."""
    entry = REGISTRY.get(name) if isinstance(name, str) else None
    if entry is None:
        raise ValueError(f"unknown task {name!r}; choose from {', '.join(REGISTRY)}")
    if isinstance(entry, str):
        entry = REGISTRY[name] = importlib.import_module(entry).SPEC
    return entry


def names() -> tuple[str, ...]:
    return tuple(REGISTRY)


def register(spec: TaskSpec) -> TaskSpec:
    """Add a task; ValueError if one of its settings is declared unlike another task's."""
    from bqlmj.settings import union

    union(
        [*(get(n).protocol.settings for n in names() if n != spec.name), spec.protocol.settings],
        f" (by task {spec.name!r})",
    )
    REGISTRY[spec.name] = spec
    return spec


def reads(spec: TaskSpec) -> tuple[str, ...]:
    """The settings a task's ``compiled`` takes, by their names in a configuration (its own
    signature says which: the cliff walk reads none, the cart-pole also its angle unit)."""
    return _parameters(spec.physics.compiled)


@functools.cache  # every run's task_key asks: a function's signature is read once per process
def _parameters(fn: Callable[..., Any]) -> tuple[str, ...]:
    return tuple(inspect.signature(fn).parameters)


def make(name: str, **settings: Any) -> Task:
    """Task ``name``'s compiled functions (``Physics.compiled``) under the ``settings`` it
    reads (``physics``, ``model_file``, ``integrator``, ``variant`` by name, ...), by names:
    the registry's edge, for a caller without a configuration (``learner.make_task`` takes
    one). ValueError for a setting the task does not read."""
    from bqlmj import variants

    spec = get(name)
    unread = sorted(set(settings) - set(reads(spec)))
    if unread:
        raise ValueError(f"the {spec.name}'s compiled functions read no {unread[0]!r}; they read {reads(spec)}")
    if "variant" in settings:  # a name, or "" for the paper's physics
        settings["variant"] = variants.get(spec, settings["variant"]) if settings["variant"] else None
    return spec.physics.compiled(**settings)


def own_settings() -> dict[str, tuple[Setting, tuple[str, ...]]]:
    """Every registered task's own setting -> (the setting, the tasks that declare it)."""
    out: dict[str, tuple[Setting, tuple[str, ...]]] = {}
    for name in names():
        for s in get(name).protocol.settings:
            out[s.name] = (s, out.get(s.name, (s, ()))[1] + (name,))
    return out


def physics_task(
    spec: TaskSpec,
    params: Any,
    physics: str,
    model_file: str,
    integrator: str,
    observe: Callable[[np.ndarray], int],
    reset: Callable[[np.random.Generator, np.ndarray], None],
    n_states: int,
    variant: Variant | None = None,
) -> Task:
    """The compiled bundle of a task with physics backends (``bqlmj.physics``)."""
    b = backend(spec, physics, params, model_file, integrator, variant)
    return Task(
        spec.name,
        b.step_fn,
        b.p,
        observe,
        reset,
        n_states,
        spec.physics.n_actions,
        len(spec.physics.state_names),
        b,
        sense=b.sense,
    )


def backend(
    spec: TaskSpec | str,
    physics: str,
    params: Any,
    model_file: str | None = None,
    integrator: str = "explicit",
    variant: Variant | str | None = None,
) -> Backend:
    """The physics backend (``bqlmj.physics.Backend``) of task ``spec`` (a ``TaskSpec`` or its
    name) under ``physics`` and physics ``variant`` (a ``bqlmj.variants.Variant``, its name, or
    ""/None for the paper's physics): the registry's edge, where names become objects."""
    from bqlmj import mujoco_backend, variants
    from bqlmj.physics import Backend, engine

    spec = get(spec) if isinstance(spec, str) else spec
    if physics not in spec.physics.choices:
        raise ValueError(
            f"unknown physics {physics!r} for the {spec.name}; choose from {', '.join(spec.physics.choices)}"
        )
    if integrator not in spec.physics.integrators:
        raise ValueError(
            f"integrator {integrator!r} is not one of the {spec.name}'s: {', '.join(spec.physics.integrators)}"
        )
    arr = params.constants()
    if variant:  # a name is resolved here; an object is checked against the physics all the same
        variant = variants.check(spec, variant, physics, model_file or "")
    eng = engine(physics)
    if not eng.mujoco:
        return Backend(spec.name, eng, spec.physics.steps[integrator], arr, arr)
    return mujoco_backend.make(spec, eng, params, model_file or None, integrator, variant or None)
