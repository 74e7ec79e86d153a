"""A task's description, in four frozen parts (``Physics``, ``Protocol``, ``Presentation``,
``Defaults``) under one ``TaskSpec``; the compiled bundle a run steps (``Task``); the protocol's
settings every task shares (``PROTOCOL``) and the metrics' meanings (``MEANINGS``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable

from bqlmj.physics import true_state
from bqlmj.settings import Setting


@dataclass
class Task:
    """What the compiled loop needs of a task under one physics."""

    name: str
    step: Callable[..., Any]  # (state, action, p) -> (reward, terminated)
    p: Any
    observe: Callable[..., Any]  # state -> tabular index
    reset: Callable[..., Any]  # (rng, state) -> None, a random start in place
    n_states: int
    n_actions: int
    state_dim: int
    backend: Any = None  # the physics backend p came from (its faults are checked after each chunk)
    to_si: Callable[[Any], Any] = staticmethod(lambda states: states)  # trace states -> SI units (the recorder's poses)
    sense: Callable[..., Any] = true_state  # (state, p) -> what the learner observes (a physics variant may add noise)

    def for_run(self, seed: int, run: int) -> "Task":
        """The task run ``run`` of seed ``seed`` learns on: this one, or (a physics variant
        whose physics differs per run) one on that run's own backend."""
        if self.backend is None:
            return self
        b = self.backend.for_run(seed, run)
        return self if b is self.backend else dataclasses.replace(self, step=b.step_fn, p=b.p, backend=b)


@dataclass(frozen=True)
class MuJoCoMap:
    """How a task's state maps onto its MJCF model (``bqlmj.mujoco_backend``), by name.

    ``joints`` and ``actuators`` are NamedTuple classes whose fields are the model's joint
    and actuator names; the backend fills them, once, at load, with each joint's ``Joint``
    and each actuator's ``ctrl`` view, so that the task's functions write
    ``j.slider.qpos[0]``, never an index into qpos."""

    model: str  # file name under models/
    joints: Any  # NamedTuple class: joint name -> Joint
    actuators: Any  # NamedTuple class: actuator name -> its ctrl (a view of length 1)
    bodies: tuple[str, ...]  # the bodies the recorder poses
    timestep: float  # the model's timestep the task needs, s
    set: Callable[..., Any]  # (state, action, params, joints, actuators): write the state and action into MuJoCo
    # Both take (state, joints, params) and return (reward, terminated):
    advance: dict[str, Callable[..., Any]]  # integrator -> the state advanced from the joints' qacc (physics "mujoco")
    read: Callable[..., Any]  # the state read back after mj_step (physics "mujoco-native")

    @property
    def required(self) -> dict[str, tuple[str, ...]]:
        """kind -> the names the task reads ("joint", "actuator", "body")."""
        return {"joint": self.joints._fields, "actuator": self.actuators._fields, "body": self.bodies}


@dataclass(frozen=True)
class Physics:
    """A task's dynamics: its state and actions, the physics it runs under, the constants the
    compiled code reads, its MuJoCo mapping and physics variants."""

    dt: float  # simulated time per step (s; 1 for tasks counted in steps)
    state_names: tuple[str, ...]  # the state vector, in order
    n_states: int  # the tabular observation's size (the discretizer's boxes or cells)
    n_actions: int
    compiled: Callable[..., Task]  # (the settings it reads, by name: physics, model_file, ...) -> Task; see ``reads``
    choices: tuple[str, ...] = ("equations",)  # the physics it runs under (bqlmj.physics.PHYSICS)
    integrators: tuple[str, ...] = ("explicit",)
    steps: dict[str, Callable[..., Any]] = field(
        default_factory=dict
    )  # integrator -> the equations' step(state, action, p)
    params: Any = None  # the dataclass of the task's constants (``constants()`` is p)
    mujoco: MuJoCoMap | None = None
    variants: dict[str, Any] = field(default_factory=dict)  # name -> bqlmj.variants.Variant (MuJoCo physics variants)


@dataclass(frozen=True)
class Protocol:
    """The paper's experiment on a task (Section 4): one learner's run, what it reports, and
    the task's own settings."""

    run: Callable[..., Any]  # (cfg, learner) -> (metrics dict, learning Phase)
    metrics: tuple[str, ...]  # what a run reports (time_s last)
    meanings: dict[str, str]  # metric -> what it means, in a few words (train's summary legend)
    learn_episodes: Callable[[Any, Any], int] = field(
        default=lambda cfg, row: cfg.episodes
    )  # learning episodes of a finished run
    settings: tuple[Setting, ...] = ()  # the task's own Settings (bqlmj.settings), beyond PROTOCOL
    check: Callable[[Any], None] | None = None  # (cfg) -> None: ValueError if its settings do not go together


@dataclass(frozen=True)
class Presentation:
    """How a task is shown: the recording's units, names, scene and policy, and its words."""

    state_units: tuple[str, ...] = ()  # the unit of each state variable ("" for none), for plots
    time_unit: str = "steps"  # "s" where a step is a span of simulated time (dt seconds)
    episode_name: str = "episodes"  # what the task calls a learning episode (the cart-pole: trials)
    action_values: tuple[Any, ...] = ()  # what each action is in the task's units (the recording's action series)
    action_label: str = "action (index)"  # that series' name, with its unit
    # (rec, path, indexes, states, last): the states before each step and the one after the last (or
    # None: the trace was cut); None: the MJCF model posed by MuJoCo
    draw_scene: Callable[..., None] | None = None
    draw_policy: Callable[..., None] | None = None  # (rec, path, Q)
    # A test episode every recording traces and draws over the policy (its scene at policy/featured):
    # the cliff walk's from the start P, the path of the paper's Figs. 6-11. None: no such episode.
    featured_test: int | None = None


@dataclass(frozen=True)
class TrainDefaults:
    """What ``python -m bqlmj.train <task>`` runs when its options are left out."""

    methods: tuple[str, ...] | None  # None: every method
    runs: int  # per method
    record_every: int  # a recorded run traces every record_every-th learning episode
    physics: str


@dataclass(frozen=True)
class Defaults:
    """Where a task's settings come from, before a preset and the command line: the paper's
    values and bqlmj's choices where the paper is silent; and what train runs by default."""

    paper: dict[str, Any]  # setting -> the paper's value, or method -> value (its Tables: alpha per method)
    choices: dict[str, Any]  # setting -> bqlmj's CHOICE for the task
    train: TrainDefaults

    def __post_init__(self) -> None:
        if isinstance(self.train, dict):  # a task written before TrainDefaults: its dict of the four
            methods = self.train.get("methods")
            train = TrainDefaults(**{**self.train, "methods": tuple(methods) if methods else None})
            object.__setattr__(self, "train", train)


@dataclass(frozen=True)
class TaskSpec:
    """Everything the package asks of one task, declared once in the task's module (``SPEC``):
    its name and title, and four parts, in the task module's section order: its ``physics``
    (:class:`Physics`), its ``protocol`` (:class:`Protocol`), its ``presentation``
    (:class:`Presentation`) and its ``defaults`` (:class:`Defaults`)."""

    name: str
    title: str
    physics: Physics
    protocol: Protocol
    presentation: Presentation
    defaults: Defaults


# The settings every task's protocol reads (their defaults: each Defaults.choices).
MAX_EPISODES, MAX_STEPS, MAX_TEST_STEPS = 10**7, 10**7, 10**15
PROTOCOL = (
    Setting(
        "episodes",
        300,
        "cliff: goal arrivals; mountain car: learning episodes; cart-pole: most trials",
        within=f"1..{MAX_EPISODES}",
    ),
    Setting(
        "max_steps",
        100_000,
        "step limit of a learning episode (cart-pole: the success length)",
        within=f"1..{MAX_STEPS}",
    ),
)
# The test phase's step limit, a setting of the tasks that test (their Protocol.settings: the cliff
# walk's and the mountain car's; the cart-pole has no test phase): one object, so that the tasks
# that read it declare it once.
TEST_MAX_STEPS = Setting("test_max_steps", 40, "step limit of a test episode", within=f"0..{MAX_TEST_STEPS}")


# What the metrics that several tasks report mean (Protocol.meanings).
MEANINGS: dict[str, str] = {
    "LE": "mean steps per learning episode",
    "cumulative": "mean return per learning episode",
    "time_s": "wall time of one run, s",
}
