"""The paper's tasks: one module each, with one ``SPEC`` (a :class:`TaskSpec`), and one registry.

A task module holds everything about its task: the dynamics as compiled functions, the
observation (discretizer), reset, sizes and state names, its protocol and metrics, its
defaults, its MuJoCo mapping and model file, its recorder scene, and its Gymnasium
environment. The rest of the package asks ``get(name)``. Adding a task: its module (with
``SPEC``), its model under ``models/`` if it has MuJoCo physics, its tests, and a line in
``REGISTRY`` (or ``register(SPEC)`` from outside the package).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import os
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from bqlmj.physics import true_state
from bqlmj.settings import Setting


@dataclass
class Task:
    """What the compiled loop needs of a task under one physics."""

    name: str
    step: Callable  # (state, action, p) -> (reward, terminated)
    p: Any
    observe: Callable  # state -> tabular index
    reset: Callable  # (rng, state) -> None, a random start in place
    n_states: int
    n_actions: int
    state_dim: int
    backend: Any = None  # the physics backend p came from (its faults are checked after each chunk)
    to_si: Callable = staticmethod(lambda states: states)  # trace states -> SI units (the recorder's poses)
    sense: Callable = true_state  # (state, p) -> what the learner observes (a physics variant may add noise)

    def for_run(self, seed: int, run: int) -> "Task":
        """The task run ``run`` of seed ``seed`` learns on: this one, or (a physics variant
        whose physics differs per run) one on that run's own backend."""
        b = self.backend.for_run(seed, run) if self.backend is not None else None
        return self if b is self.backend else dataclasses.replace(self, step=b.step_fn, p=b.p, backend=b)


@dataclass(frozen=True)
class MuJoCoMap:
    """How a task's state maps onto its MJCF model (``bqlmj.mujoco_backend``), by name.

    ``joints`` and ``actuators`` are NamedTuple classes whose fields are the model's joint
    and actuator names; the backend fills them, once, at load, with each joint's ``Joint``
    and each actuator's ``ctrl`` view, so that the task's functions write
    ``j.slider.qpos[0]``, never an index into qpos."""

    model: str  # file name under models/
    joints: type  # NamedTuple: joint name -> Joint
    actuators: type  # NamedTuple: actuator name -> its ctrl (a view of length 1)
    bodies: tuple  # the bodies the recorder poses
    timestep: float  # the model's timestep the task needs, s
    set: Callable  # (state, action, params, joints, actuators): write the state and action into MuJoCo
    # Both take (state, joints, params) and return (reward, terminated):
    advance: dict  # integrator -> the state advanced from the joints' qacc (physics "mujoco")
    read: Callable  # the state read back after mj_step (physics "mujoco-native")

    @property
    def required(self) -> dict:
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
    compiled: Callable  # (the settings it reads, by name: physics, model_file, ...) -> Task; see ``reads``
    choices: tuple[str, ...] = ("equations",)  # the physics it runs under (bqlmj.physics.PHYSICS)
    integrators: tuple[str, ...] = ("explicit",)
    steps: dict = field(default_factory=dict)  # integrator -> the equations' step(state, action, p)
    params: Any = None  # the dataclass of the task's constants (``constants()`` is p)
    mujoco: MuJoCoMap | None = None
    variants: dict = field(default_factory=dict)  # name -> bqlmj.variants.Variant (MuJoCo physics variants)


@dataclass(frozen=True)
class Protocol:
    """The paper's experiment on a task (Section 4): one learner's run, what it reports, and
    the task's own settings."""

    run: Callable  # (cfg, learner) -> (metrics dict, learning Phase)
    metrics: tuple[str, ...]  # what a run reports (time_s last)
    meanings: dict  # metric -> what it means, in a few words (train's summary legend)
    learn_episodes: Callable = field(default=lambda cfg, row: cfg.episodes)  # learning episodes of a finished run
    settings: tuple = ()  # the task's own Settings (bqlmj.settings), beyond PROTOCOL
    check: Callable | None = None  # (cfg) -> None: ValueError if its settings do not go together


@dataclass(frozen=True)
class Presentation:
    """How a task is shown: the recording's units, names, scene and policy, and its words."""

    state_units: tuple[str, ...] = ()  # the unit of each state variable ("" for none), for plots
    time_unit: str = "steps"  # "s" where a step is a span of simulated time (dt seconds)
    episode_name: str = "episodes"  # what the task calls a learning episode (the cart-pole: trials)
    action_values: tuple = ()  # what each action is in the task's units (the recording's action series)
    action_label: str = "action (index)"  # that series' name, with its unit
    draw_scene: Callable | None = None  # (rec, path, indexes, states); None: the MJCF model posed by MuJoCo
    draw_policy: Callable | None = None  # (rec, path, Q)


@dataclass(frozen=True)
class Defaults:
    """Where a task's settings come from, before a preset and the command line: the paper's
    values and bqlmj's choices where the paper is silent."""

    paper: dict  # setting -> the paper's value, or method -> value (its Tables: alpha per method)
    choices: dict  # setting -> bqlmj's CHOICE for the task
    train: dict  # train's defaults: methods, runs, record_every, physics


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
    Setting("test_max_steps", 40, "step limit of a test episode", within=f"0..{MAX_TEST_STEPS}"),
    Setting("test_episodes", 40, "mountain car: test starts", within=f"0..{MAX_EPISODES}"),
)


# What the metrics that several tasks report mean (Protocol.meanings).
MEANINGS = {
    "LE": "mean steps per learning episode",
    "cumulative": "mean return per learning episode",
    "time_s": "wall time of one run, s",
}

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
def _parameters(fn: Callable) -> tuple[str, ...]:
    return tuple(inspect.signature(fn).parameters)


def make(name: str, **settings) -> Task:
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
    out: dict = {}
    for name in names():
        for s in get(name).protocol.settings:
            out[s.name] = (s, out.get(s.name, (s, ()))[1] + (name,))
    return out


def physics_task(
    spec: TaskSpec, params, physics: str, model_file: str, integrator: str, observe, reset, n_states: int, variant=None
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


def backend(spec, physics: str, params, model_file: str | None = None, integrator: str = "explicit", variant=None):
    """The physics backend (``bqlmj.physics.Backend``) of task ``spec`` (a ``TaskSpec`` or its
    name) under ``physics`` and physics ``variant`` (a ``bqlmj.variants.Variant``, its name, or
    ""/None for the paper's physics): the registry's edge, where names become objects."""
    from bqlmj import mujoco_backend, variants
    from bqlmj.physics import Backend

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
    if physics == "equations":
        return Backend(spec.name, physics, spec.physics.steps[integrator], arr, arr)
    return mujoco_backend.make(spec, physics, params, model_file or None, integrator, variant or None)


def as_params(params, cls):
    """``params`` as the task's constants ``cls``: an instance, or a dict of its fields (what
    an env spec's JSON round trip gives back); ValueError naming an unknown field."""
    if isinstance(params, cls):
        return params
    if isinstance(params, dict):
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - fields)
        if unknown:
            raise ValueError(f"{cls.__name__} has no field {unknown[0]!r}; its fields: {', '.join(sorted(fields))}")
        return cls(**params)
    raise ValueError(f"params must be a {cls.__name__} or a dict of its fields, got {params!r}")


def real_vector(state, n: int, what: str) -> np.ndarray:
    """``state`` as n finite float64 numbers; ValueError for anything else (bools, complex
    numbers, strings, objects, wrong shapes, NaN or infinity)."""
    raw = np.asarray(state)
    bools = any(
        isinstance(v, (bool, np.bool_)) for v in np.asarray(state, dtype=object).ravel()
    )  # True in a list of floats
    if bools or raw.dtype.kind not in "iuf" or raw.shape != (n,) or not np.all(np.isfinite(raw)):
        raise ValueError(f"{what} must be {n} finite real numbers, got {state!r}")
    return raw.astype(np.float64)


def valid_action(action, n: int) -> int:
    """``action`` as an int in [0, n); ValueError for bools, floats and the rest."""
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < n:
        raise ValueError(f"action must be an integer in [0, {n}), got {action!r}")
    return int(action)


def _display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_render_mode(render_mode, modes) -> str | None:
    """``render_mode`` if the env has it (``human`` only where a display exists); ValueError otherwise."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {', '.join(modes)} or None, got {render_mode!r}")
    if render_mode == "human" and not _display():
        raise ValueError(
            "render_mode='human' needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            "use render_mode='rgb_array' (headless with MUJOCO_GL=egl or osmesa)"
        )
    return render_mode


def _noise_rng(b):
    """The noise stream a MuJoCo backend's step draws from (its ``Extras``), if any."""
    return getattr(getattr(b.p, "extras", None), "rng", None)


class PhysicsEnv(gym.Env):
    """What the cart-pole and mountain-car environments share: a float64 state vector that
    the chosen physics backend advances in place, and resets from the task's own compiled
    ``reset`` or from ``options={"state": ...}`` checked by the task's ``check_state``."""

    metadata = {"render_modes": ["rgb_array", "human"]}
    task: str
    n_actions: int
    params_type: type  # the task's constants (a dataclass); a dict of its fields is taken too (a spec's JSON)
    render_fps: float  # frames per second of a video of the steps

    def __init__(
        self,
        physics: str,
        params,
        observation_space: gym.spaces.Box,
        integrator: str = "explicit",
        render_mode: str | None = None,
        variant: str = "",
        width: int = 640,
        height: int = 480,
        camera: int | str | None = None,
    ):
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive number of pixels, got {v!r}")
        if camera is not None and not isinstance(camera, (int, str)):
            raise ValueError(f"camera must be a camera's name or index in the model, got {camera!r}")
        self.width, self.height, self.camera = int(width), int(height), camera
        self._scene = None
        self.params, self.physics, self.variant, self.integrator = params, physics, variant, integrator
        self._run_seed = None  # a per-run variant's draw (reset), so that a copy rebuilds the same physics
        self.task_spec = get(self.task)  # the env's constructor is an edge: the task's name resolved once
        self._physics = self.backend = backend(self.task_spec, physics, params, integrator=integrator, variant=variant)
        # "human" is offered only where a display exists (Gymnasium's check_env makes the env in every mode)
        modes = [m for m in self.metadata["render_modes"] if m != "human" or _display()]
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": self.render_fps}
        self.action_space = gym.spaces.Discrete(self.n_actions)
        self.observation_space = observation_space
        self.state = np.zeros(observation_space.shape)

    def render(self):
        """The MJCF model posed at the current state, seen by its first camera: an RGB array
        (``rgb_array``) or MuJoCo's viewer (``human``)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' to gym.make")
            return None
        import mujoco

        spec = self.task_spec
        if self._scene is None:
            from bqlmj.mujoco_backend import load_model

            own = self.backend.model_data  # MuJoCo physics: the model it steps (a variant's own)
            model = own[0] if own is not None else load_model(spec, None, getattr(self.params, "dt", None))
            data = mujoco.MjData(model)
            if self.render_mode == "human":
                import mujoco.viewer

                self._scene = (model, data, mujoco.viewer.launch_passive(model, data))
            else:
                buf = (model.vis.global_.offwidth, model.vis.global_.offheight)
                if self.width > buf[0] or self.height > buf[1]:
                    raise ValueError(
                        f"a {self.width}x{self.height} frame is larger than the model's offscreen "
                        f"buffer ({buf[0]}x{buf[1]}: <visual><global offwidth offheight> in its MJCF)"
                    )
                try:
                    self._scene = (model, data, mujoco.Renderer(model, self.height, self.width))
                except Exception as e:  # no OpenGL to render with: one line, not MuJoCo's traceback
                    raise RuntimeError(
                        f"rgb_array rendering needs OpenGL: {str(e).splitlines()[0]} (MUJOCO_GL="
                        f"{os.environ.get('MUJOCO_GL', 'unset')}; set MUJOCO_GL=egl or osmesa before "
                        "MuJoCo is imported)"
                    ) from None
        model, data, out = self._scene
        from bqlmj.mujoco_backend import views

        spec.physics.mujoco.set(self.state, 0, self.params.constants(), *views(spec, data))
        mujoco.mj_forward(model, data)  # poses and cameras (a data of its own: the physics' is untouched)
        if self.render_mode == "human":
            out.sync()
            return None
        camera = self.camera if self.camera is not None else (0 if model.ncam else -1)
        if (
            isinstance(camera, str)
            and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0
            or isinstance(camera, int)
            and not -1 <= camera < model.ncam
        ):
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"the {self.task}'s model has no camera {camera!r}; it has {names} (or -1, free)")
        out.update_scene(data, camera=camera)
        return out.render().copy()

    @property
    def model(self):
        """The ``mujoco.MjModel`` the physics steps (MuJoCo physics), else None."""
        own = self.backend.model_data
        return own[0] if own is not None else None

    @property
    def data(self):
        """The ``mujoco.MjData`` the physics steps (MuJoCo physics), else None. The env's state
        is ``env.state``: the data holds the last step's, written as the task maps it."""
        own = self.backend.model_data
        return own[1] if own is not None else None

    def __getstate__(self):
        """A copy or pickle holds what rebuilds the physics, not its MuJoCo model and data: the
        compiled step reaches those through addresses, which a copy must not share (nor a
        pickle carry to another process). The noise stream's position travels with it."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_physics", "backend", "_scene", "task_spec")}
        rng = _noise_rng(self.backend)
        state["_noise_state"] = rng.bit_generator.state if rng is not None else None
        state["_drawn"] = self.backend is not self._physics
        return state

    def __setstate__(self, state):
        noise, drawn = state.pop("_noise_state"), state.pop("_drawn")
        self.__dict__.update(state)
        self._scene, self.task_spec = None, get(self.task)
        self._physics = self.backend = backend(
            self.task_spec, self.physics, self.params, integrator=self.integrator, variant=self.variant
        )
        if drawn:
            self.backend = self._physics.for_run(self._run_seed, 0)
        rng = _noise_rng(self.backend)
        if rng is not None and noise is not None:
            rng.bit_generator.state = noise

    def close(self):
        if self._scene is not None:
            self._scene[2].close()
            self._scene = None

    @staticmethod
    def check_state(state, params) -> np.ndarray:
        raise NotImplementedError

    @staticmethod
    def reset_state(rng, state) -> None:
        raise NotImplementedError

    bounded: tuple = ()  # the state's entries that Gymnasium's {"low", "high"} reset options draw (the rest 0)

    def bounded_start(self, options: dict) -> np.ndarray:
        """A start drawn as Gymnasium's classic-control envs draw it from ``options["low"]`` and
        ``["high"]``: the ``bounded`` entries uniform in [low, high], the others 0."""
        low, high = options.get("low"), options.get("high")
        ok = all(
            isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
            for v in (low, high)
        )
        if not ok or low > high:
            raise ValueError(
                f"reset options low and high must be finite numbers with low <= high, got {low!r}, {high!r}"
            )
        state = np.zeros(self.observation_space.shape)
        state[list(self.bounded)] = self.np_random.uniform(low, high, size=len(self.bounded))
        return state

    def info(self, action: int) -> dict:
        return {}

    def observation(self) -> np.ndarray:
        """What the agent observes: the state, or with a physics variant's observation noise."""
        return np.array(self.backend.sense(self.state, self.backend.p), dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self._physics.remake is not None and (seed is not None or self.backend is self._physics):
            # a per-run variant (noise streams, randomized parameters): its physics is drawn from
            # the env's seed at the first reset and at every seeded one
            self._run_seed = int(self.np_random.integers(2**63 - 1))
            self.backend = self._physics.for_run(self._run_seed, 0)
        if options and "state" in options:
            self.state = self.check_state(options["state"], self.params)
        elif options and ("low" in options or "high" in options):
            self.state = self.check_state(self.bounded_start(options), self.params)
        else:
            self.state = np.zeros(self.observation_space.shape)
            self.reset_state(self.np_random, self.state)
        return self.observation(), {}

    def step(self, action):
        action = valid_action(action, self.n_actions)
        reward, terminated = self.backend.step(self.state, action)
        if not np.all(np.isfinite(self.state)):
            raise ValueError(
                f"the {self.task} state became non-finite ({self.state.tolist()}) in this step: "
                "the state it started from is beyond what the dynamics can take"
            )
        return self.observation(), float(reward), bool(terminated), False, self.info(action)
