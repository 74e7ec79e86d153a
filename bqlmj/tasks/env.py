"""The Gymnasium environment the cart-pole and the mountain car share (``PhysicsEnv``: a state vector
that the chosen physics advances), and the checks every env makes of what it is given."""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING, Any, Sequence, TypeVar, cast

import gymnasium as gym
import numpy as np

from bqlmj.tasks.registry import backend, get

if TYPE_CHECKING:
    from bqlmj.physics import Backend
    from bqlmj.tasks.spec import TaskSpec

P = TypeVar("P")


def as_params(params: Any, cls: type[P]) -> P:
    """``params`` as the task's constants ``cls``: an instance, or a dict of its fields (what
    an env spec's JSON round trip gives back); ValueError naming an unknown field."""
    if isinstance(params, cls):
        return params
    if isinstance(params, dict):
        fields = {f.name for f in dataclasses.fields(cast(Any, cls))}
        unknown = sorted(set(params) - fields)
        if unknown:
            raise ValueError(f"{cls.__name__} has no field {unknown[0]!r}; its fields: {', '.join(sorted(fields))}")
        return cls(**params)
    raise ValueError(f"params must be a {cls.__name__} or a dict of its fields, got {params!r}")


def real_vector(state: Any, n: int, what: str) -> np.ndarray:
    """``state`` as n finite float64 numbers; ValueError for anything else (bools, complex
    numbers, strings, objects, wrong shapes, NaN or infinity)."""
    raw = np.asarray(state)
    bools = any(
        isinstance(v, (bool, np.bool_)) for v in np.asarray(state, dtype=object).ravel()
    )  # True in a list of floats
    if bools or raw.dtype.kind not in "iuf" or raw.shape != (n,) or not np.all(np.isfinite(raw)):
        raise ValueError(f"{what} must be {n} finite real numbers, got {state!r}")
    return raw.astype(np.float64)


def valid_action(action: Any, n: int) -> int:
    """``action`` as an int in [0, n); ValueError for bools, floats and the rest."""
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < n:
        raise ValueError(f"action must be an integer in [0, {n}), got {action!r}")
    return int(action)


def _display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_render_mode(render_mode: Any, modes: Sequence[str]) -> str | None:
    """``render_mode`` if the env has it (``human`` only where a display exists); ValueError otherwise."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {', '.join(modes)} or None, got {render_mode!r}")
    if render_mode == "human" and not _display():
        raise ValueError(
            "render_mode='human' needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            "use render_mode='rgb_array' (headless with MUJOCO_GL=egl or osmesa)"
        )
    return render_mode


def _noise_rng(b: Backend) -> np.random.Generator | None:
    """The noise stream a MuJoCo backend's step draws from (its ``Extras``), if any."""
    return getattr(getattr(b.p, "extras", None), "rng", None)


class PhysicsEnv(gym.Env[np.ndarray, np.int64]):
    """What the cart-pole and mountain-car environments share: a float64 state vector that
    the chosen physics backend advances in place, and resets from the task's own compiled
    ``reset`` or from ``options={"state": ...}`` checked by the task's ``check_state``."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"]}
    render_mode: str | None
    action_space: gym.spaces.Discrete
    observation_space: gym.spaces.Box
    state: np.ndarray  # the physics' state vector, advanced in place
    width: int
    height: int
    camera: int | str | None
    params: Any  # the task's constants (a dataclass, ``params_type``)
    physics: str
    variant: str
    integrator: str
    task_spec: TaskSpec
    backend: Backend  # the physics the env steps (a per-run variant's own, drawn at reset)
    task: str
    n_actions: int
    params_type: type  # the task's constants (a dataclass); a dict of its fields is taken too (a spec's JSON)
    render_fps: float  # frames per second of a video of the steps

    def __init__(
        self,
        physics: str,
        params: Any,
        observation_space: gym.spaces.Box,
        integrator: str = "explicit",
        render_mode: str | None = None,
        variant: str = "",
        width: int = 640,
        height: int = 480,
        camera: int | str | None = None,
    ) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive number of pixels, got {v!r}")
        if camera is not None and not isinstance(camera, (int, str)):
            raise ValueError(f"camera must be a camera's name or index in the model, got {camera!r}")
        self.width, self.height, self.camera = int(width), int(height), camera
        self._scene: tuple[Any, Any, Any] | None = None  # (model, data, renderer or viewer)
        self.params, self.physics, self.variant, self.integrator = params, physics, variant, integrator
        self._run_seed: int | None = None  # a per-run variant's draw (reset), so that a copy rebuilds the same physics
        self.task_spec = get(self.task)  # the env's constructor is an edge: the task's name resolved once
        self._physics = self.backend = backend(self.task_spec, physics, params, integrator=integrator, variant=variant)
        # "human" is offered only where a display exists (Gymnasium's check_env makes the env in every mode)
        modes = [m for m in self.metadata["render_modes"] if m != "human" or _display()]
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": self.render_fps}
        self.action_space = gym.spaces.Discrete(self.n_actions)
        self.observation_space = observation_space
        self.state = np.zeros(observation_space.shape)

    def render(self) -> np.ndarray | None:
        """The MJCF model posed at the current state, seen by its first camera: an RGB array
        (``rgb_array``) or MuJoCo's viewer (``human``)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' to gym.make")
            return None
        import mujoco

        spec = self.task_spec
        if self._scene is None:
            from bqlmj.mujoco_backend import load_model

            own = self.backend.drawn  # MuJoCo physics: the model it steps, drawn (a variant's own)
            model = own if own is not None else load_model(spec, None, getattr(self.params, "dt", None))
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

        assert spec.physics.mujoco is not None  # a PhysicsEnv's task has a MuJoCo model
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
    def model(self) -> Any:
        """The ``mujoco.MjModel`` the physics steps (MuJoCo physics), else None: the MJCF model's
        physics-only copy where it has one (no geoms, cameras or lights; ``render`` draws the model)."""
        own = self.backend.model_data
        return own[0] if own is not None else None

    @property
    def data(self) -> Any:
        """The ``mujoco.MjData`` the physics steps (MuJoCo physics), else None. The env's state
        is ``env.state``: the data holds the last step's, written as the task maps it."""
        own = self.backend.model_data
        return own[1] if own is not None else None

    def __getstate__(self) -> dict[str, Any]:
        """A copy or pickle holds what rebuilds the physics, not its MuJoCo model and data: the
        compiled step reaches those through addresses, which a copy must not share (nor a
        pickle carry to another process). The noise stream's position travels with it."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_physics", "backend", "_scene", "task_spec")}
        rng = _noise_rng(self.backend)
        state["_noise_state"] = rng.bit_generator.state if rng is not None else None
        state["_drawn"] = self.backend is not self._physics
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        noise, drawn = state.pop("_noise_state"), state.pop("_drawn")
        self.__dict__.update(state)
        self._scene, self.task_spec = None, get(self.task)
        self._physics = self.backend = backend(
            self.task_spec, self.physics, self.params, integrator=self.integrator, variant=self.variant
        )
        if drawn:
            self.backend = self._physics.for_run(cast(int, self._run_seed), 0)  # drawn: a seed was drawn
        rng = _noise_rng(self.backend)
        if rng is not None and noise is not None:
            rng.bit_generator.state = noise

    def close(self) -> None:
        if self._scene is not None:
            self._scene[2].close()
            self._scene = None

    @staticmethod
    def check_state(state: Any, params: Any) -> np.ndarray:
        raise NotImplementedError

    @staticmethod
    def reset_state(rng: np.random.Generator, state: np.ndarray) -> None:
        raise NotImplementedError

    bounded: tuple[
        int, ...
    ] = ()  # the state's entries that Gymnasium's {"low", "high"} reset options draw (the rest 0)

    def bounded_start(self, options: dict[str, Any]) -> np.ndarray:
        """A start drawn as Gymnasium's classic-control envs draw it from ``options["low"]`` and
        ``["high"]``: the ``bounded`` entries uniform in [low, high], the others 0."""
        low: Any = options.get("low")
        high: Any = options.get("high")
        ok = all(
            isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
            for v in (low, high)
        )
        if not ok or low > high:
            raise ValueError(
                f"reset options low and high must be finite numbers with low <= high, got {low!r}, {high!r}"
            )
        state = np.zeros(self.observation_space.shape or ())
        state[list(self.bounded)] = self.np_random.uniform(low, high, size=len(self.bounded))
        return state

    def info(self, action: int) -> dict[str, Any]:
        """The step's info, after it."""
        return {}

    @staticmethod
    def infos(states: np.ndarray, actions: np.ndarray, terminated: np.ndarray, p: Any) -> dict[str, np.ndarray]:
        """``info`` of many envs after a step (the vector env's): name -> a new array of one entry
        per row of ``states``, ``actions`` and ``terminated``; tests/tasks/test_vector.py holds the two
        equal, as ``SyncVectorEnv`` gathers ``info``."""
        return {}

    def observation(self) -> np.ndarray:
        """What the agent observes: the state, or with a physics variant's observation noise."""
        return np.array(self.backend.sense(self.state, self.backend.p), dtype=np.float64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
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

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = valid_action(action, self.n_actions)
        reward, terminated = self.backend.step(self.state, action)
        if not np.all(np.isfinite(self.state)):
            raise ValueError(
                f"the {self.task} state became non-finite ({self.state.tolist()}) in this step: "
                "the state it started from is beyond what the dynamics can take"
            )
        return self.observation(), float(reward), bool(terminated), False, self.info(action)
