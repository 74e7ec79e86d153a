"""Physics variants of the MuJoCo tasks: what the paper's equations leave out.

A variant (``Physics.variants``, defined in each task's module) is a named change of a
task's MuJoCo physics; the paper's rules (forces, failure bounds, clips, goal) stay:

- **model edits** (friction, damping, masses, lengths, timestep, integrator): each an
  edit of the task's MJCF, written to ``models/variants/<task>-<name>.xml`` by
  ``python -m bqlmj.variants`` (the files are committed; a test checks that they are
  what the edits make, so the edit is the one source and the file what MuJoCo loads);
- **sub-stepping**: ``substeps`` calls of mj_step per control step, the control held
  (the model's timestep is dt / substeps; ``mujoco-native`` only, as is RK4);
- **actuation and sensing noise**: Gaussian noise of standard deviation ``force_sd``
  added to the actuator's control each step, and of ``obs_sd`` (per state component)
  added to the state the learner observes, before discretization; the dynamics and the
  failure bounds see the true state;
- **randomization**: edits whose factors are drawn per run, ``U(1 - w, 1 + w)``, from
  the run's own seed (``SeedSequence(seed, spawn_key=(run, RANDOMIZE))``); the noise
  draws use ``spawn_key=(run, NOISE)``, so neither touches the learner's stream.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from bqlmj.physics import engine, model_path

if TYPE_CHECKING:
    from bqlmj.tasks.spec import TaskSpec

Edit = Callable[[ET.Element, Any], None]  # edit(root, value): a change of the MJCF tree, in place

NOISE, RANDOMIZE = 1, 2  # the second spawn_key entry of a run's noise and randomization streams
FOLDER = "variants"  # under models/


@dataclass(frozen=True)
class Variant:
    name: str
    title: str  # what changes, with its size
    edits: tuple[tuple[Edit, Any], ...] = ()  # ((edit, value), ...): edit(root, value) changes the MJCF tree in place
    substeps: int = 1  # mj_step calls per control step (the model's timestep is dt / substeps)
    native_only: bool = False  # an mj_step integrator (sub-steps, RK4): physics mujoco-native only
    force_sd: float = 0.0  # std of the noise added to the actuator's control (the task's force units)
    obs_sd: tuple[float, ...] = ()  # std of the observation noise per state component (the state's units)
    randomize: tuple[
        tuple[Edit, float], ...
    ] = ()  # ((edit, w), ...): edit(root, factor) with factor ~ U(1 - w, 1 + w) per run
    axis: str = ""  # what it perturbs (the robustness figure's panels)
    size: float = 0.0  # how much, on that axis (a relative change, or a level)

    def file(self, task: str) -> str | None:
        """Its model file under models/, if it edits the model."""
        return f"{FOLDER}/{task}-{self.name}.xml" if self.edits else None

    @property
    def per_run(self) -> bool:
        """Whether each run gets its own physics (noise streams, drawn parameters)."""
        return bool(self.force_sd or self.obs_sd or self.randomize)


# --- edits of an MJCF tree -------------------------------------------------------------------


def _find(root: ET.Element, path: str) -> ET.Element:
    el = root.find(path)
    if el is None:
        raise ValueError(f"the model has no {path}")
    return el


def _numbers(el: ET.Element, attr: str) -> list[float]:
    return [float(v) for v in el.get(attr, "").split()]


def _write_numbers(el: ET.Element, attr: str, values: Any) -> None:
    el.set(attr, " ".join(repr(float(v)) for v in values))  # repr: every digit, as the base model's


def set_attr(root: ET.Element, path: str, attr: str, value: Any) -> None:
    """Set ``path``'s ``attr`` to ``value`` (a word, or numbers written with every digit)."""
    el = _find(root, path)
    el.set(attr, value) if isinstance(value, str) else _write_numbers(el, attr, np.atleast_1d(value))


def scale_attr(root: ET.Element, path: str, attr: str, factors: Any) -> None:
    """Multiply the numbers of ``path``'s ``attr`` by ``factors`` (one, or one per number)."""
    el = _find(root, path)
    values = _numbers(el, attr)
    _write_numbers(el, attr, np.array(values) * np.broadcast_to(np.asarray(factors, float), len(values)))


# --- building a variant's model ---------------------------------------------------------------


def _parse(path: Path) -> ET.Element:
    return ET.parse(path, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))).getroot()


def model_text(spec: TaskSpec, variant: Variant, factors: dict[str, float] | None = None) -> str:
    """The variant's MJCF: the task's model with the variant's edits (and, for a randomized
    variant, ``factors``: edit name -> factor) applied."""
    mj = spec.physics.mujoco
    assert mj is not None, f"the {spec.name} has no MuJoCo model"
    root = _parse(model_path(mj.model))
    for edit, value in variant.edits:
        edit(root, value)
    for edit, _ in variant.randomize:
        edit(root, (factors or {})[edit.__name__])
    root.set("model", f"{root.get('model')} {variant.name}")
    head = (
        f"<!-- Generated by `python -m bqlmj.variants` from {mj.model}; do not edit by hand.\n"
        f"     Variant {variant.name!r}: {variant.title}. -->\n"
    )
    return head + ET.tostring(root, encoding="unicode") + "\n"


def draw(variant: Variant, seed: int, run: int) -> dict[str, float]:
    """A randomized variant's factors for run ``run`` of seed ``seed``: edit name -> factor."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, RANDOMIZE)))
    return {edit.__name__: float(rng.uniform(1.0 - w, 1.0 + w)) for edit, w in variant.randomize}


def noise_rng(seed: int, run: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, NOISE)))


def get(spec: TaskSpec, name: str) -> Variant:
    """The task's variant ``name``; ValueError naming the choices if it has none such."""
    if name not in spec.physics.variants:
        have = ", ".join(spec.physics.variants) or "none"
        raise ValueError(f"the {spec.name} has no physics variant {name!r} (its variants: {have})")
    return spec.physics.variants[name]


def check(spec: TaskSpec, variant: "str | Variant", physics: str, model_file: str = "") -> Variant:
    """The variant (or the task's variant of that name), after checking that it can run under
    ``physics`` (and ``model_file``)."""
    v = variant if isinstance(variant, Variant) else get(spec, variant)
    name, eng = v.name, engine(physics)
    if not eng.mujoco:
        raise ValueError(f"variant {name!r} changes MuJoCo's physics: use --physics mujoco or mujoco-native")
    if v.native_only and not eng.native:
        raise ValueError(f"variant {name!r} is an mj_step integration: use --physics mujoco-native")
    if model_file and v.edits:
        raise ValueError(f"variant {name!r} has its own model ({v.file(spec.name)}); leave out --model-file")
    return v
