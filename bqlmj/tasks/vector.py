"""Vector envs of the cart-pole and the mountain car: N states stepped by the task's own
compiled step (one source of truth), in one compiled call, with Gymnasium's next-step
autoreset. ``gym.make_vec("bqlmj/CartPole-v0", num_envs=N, vectorization_mode=
"vector_entry_point")``. On MuJoCo (``physics="mujoco"`` or ``"mujoco-native"``) each env
has its own MjData, made as a single env makes its backend, and the one compiled call steps
them all through the single env's own compiled MuJoCo step: no Python between envs, and the
same steps as N single envs by construction.

Env i draws its starts from ``np_random`` seeded ``seed + i``, as ``SyncVectorEnv`` seeds
its sub-envs, so a vector env equals N single envs step for step. ``reset(options=
{"reset_mask": mask})`` resets only the envs where ``mask`` is True (Gymnasium's partial reset);
a step's ``info`` is the single env's, gathered as ``SyncVectorEnv`` gathers it (``infos``);
``render_mode="rgb_array"`` renders a frame per env (``render()``: a tuple, as SyncVectorEnv's).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space
from numba import njit, typed

from bqlmj.physics import engine
from bqlmj.tasks import get
from bqlmj.tasks.cartpole import CartPoleEnv, CartPoleParams
from bqlmj.tasks.mountaincar import MountainCarEnv, MountainCarParams

_COMPILED: dict[tuple[Any, Any], tuple[Any, Any]] = {}


def compiled(step: Callable[..., Any], reset: Callable[..., Any]) -> tuple[Any, Any]:
    """(step_all, reset_all) for one task's step and reset, compiled once per process with
    both bound as direct calls (a function passed as an argument is an indirect call and
    costs numba a type check on every call)."""
    if (step, reset) in _COMPILED:
        return _COMPILED[step, reset]

    @njit(nogil=True)
    def step_all(rngs, states, actions, n_actions, p, max_steps, elapsed, resetting, rewards, ended):
        """One step of every env, in place, with next-step autoreset: an env that ended on the
        last step starts anew from its own stream instead (reward 0, not ended); the others
        step (with the physics' ``p``, which all share) and count their steps against
        ``max_steps`` (0: no limit). ``ended`` receives (terminated, truncated). Returns the
        index of the first action outside [0, n_actions) (then nothing stepped), else -1."""
        for i in range(actions.shape[0]):
            if actions[i] < 0 or actions[i] >= n_actions:
                return i
        terminated, truncated = ended[0], ended[1]
        for i in range(states.shape[0]):
            if resetting[i]:
                reset(rngs[i], states[i])
                rewards[i], terminated[i], truncated[i], elapsed[i] = 0.0, False, False, 0
                resetting[i] = False
            else:
                r, term = step(states[i], actions[i], p)
                n = elapsed[i] + 1
                trunc = max_steps > 0 and n >= max_steps
                rewards[i], terminated[i], truncated[i], elapsed[i] = r, term, trunc, n
                resetting[i] = term or trunc
        return -1

    @njit(nogil=True)
    def reset_all(rngs, states, mask):
        for i in range(states.shape[0]):
            if mask[i]:
                reset(rngs[i], states[i])

    _COMPILED[step, reset] = step_all, reset_all
    return step_all, reset_all


class PhysicsVectorEnv(gym.vector.VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` copies of a physics env (``single``) stepped together by one compiled call."""

    metadata: dict[str, Any] = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}
    single: Any  # the single env class this vectorizes
    params: Any  # the task's constants, one for every env
    render_mode: str | None
    physics: str
    num_envs: int
    max_episode_steps: int | None
    single_observation_space: gym.spaces.Box
    single_action_space: gym.spaces.Discrete
    observation_space: gym.spaces.Space[Any]  # the single env's, batched
    action_space: gym.spaces.Space[Any]
    states: np.ndarray  # (num_envs, state size)
    rngs: Any  # a numba typed list: env i's np.random.Generator
    elapsed: np.ndarray  # steps since each env's reset
    resetting: np.ndarray  # the envs that start anew on the next step (next-step autoreset)
    with_info: bool  # a step's info as SyncVectorEnv's (else {})

    def __init__(
        self,
        num_envs: int,
        physics: str = "equations",
        params: Any = None,
        max_episode_steps: int | None = None,
        integrator: str = "explicit",
        render_mode: str | None = None,
        info: bool = True,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        spec = get(self.single.task)
        if physics not in spec.physics.choices:
            raise ValueError(f"physics must be one of {', '.join(spec.physics.choices)}, got {physics!r}")
        if integrator == "explicit":  # as the single env: mj_step integrates semi-implicitly
            integrator = engine(physics).integrator(spec.physics.integrators) or integrator
        kw = ({} if integrator == "explicit" else {"integrator": integrator}) | (
            {} if params is None else {"params": params}
        )
        one = self.single(physics, render_mode=render_mode, **kw)  # checks params, integrator, mode
        self.params, self.render_mode = one.params, render_mode
        # CHOICE: a step's info as SyncVectorEnv gathers the single envs' (info=False: {}, as
        # Gymnasium's own CartPoleVectorEnv gives it, for speed: bench --vector measures both)
        if not isinstance(info, bool):
            raise ValueError(f"info must be True or False, got {info!r}")
        self.with_info = info
        self.physics, self.num_envs, self.max_episode_steps = physics, num_envs, max_episode_steps
        self._one = one  # draws the frames (its own MjData: no env's physics is touched)
        self._warnings, self._maxval = None, np.inf
        if engine(physics).mujoco:
            import mujoco

            from bqlmj import mujoco_backend

            self._warnings, self._maxval = mujoco_backend._WARNINGS, mujoco.mjMAXVAL
        # One physics for all: the equations' constants, or one MuJoCo backend (its MjData). A MuJoCo
        # step keeps nothing in MjData from one step to the next (the task writes the whole state
        # and the force in before mj_step's work and reads the state back after), so N envs share
        # one MjData, hot in the cache: the same steps as N single envs (tests/tasks/test_vector.py),
        # about 5x faster than an MjData each (bench --vector, N = 1024, load 2.9: 0.54 against 0.11 M).
        self._backend = one.backend
        self._step_all, self._reset_all = compiled(one.backend.step_fn, self.single.reset_state)
        self.single_observation_space, self.single_action_space = one.observation_space, one.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.states = np.zeros((num_envs, self.single_observation_space.shape[0]))
        self.rngs = typed.List([np.random.default_rng() for _ in range(num_envs)])
        self.elapsed = np.zeros(num_envs, np.int64)
        self.resetting = np.zeros(num_envs, np.bool_)
        self._reset_once = False  # step() before the first reset() is refused, as gym.make's envs refuse it

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed if seed is None or isinstance(seed, int) else int(list(seed)[0]))
        seeds = None
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) takes one int or {self.num_envs} of them, got {len(seeds)}")
        unknown = set(options or {}) - {"state", "reset_mask"}
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {', '.join(sorted(map(str, unknown)))}; the vector "
                f"{self.single.task} takes 'state' (one state or one per env) and 'reset_mask'"
            )
        mask = np.ones(self.num_envs, np.bool_)
        if options and "reset_mask" in options:  # Gymnasium's partial reset: only these envs start anew
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be {self.num_envs} booleans, got {options['reset_mask']!r}"
                )
            if not self._reset_once and not mask.all():
                raise gym.error.ResetNeeded("the first reset() resets every env: no env has a state yet")
        if seeds is not None:  # as SyncVectorEnv: env i takes seed i only if it resets; the others keep their streams
            for k in np.flatnonzero(mask):
                self.rngs[k] = gym.utils.seeding.np_random(seeds[k])[0]
        if options and "state" in options:  # one start for every env, or a row each
            given = np.asarray(options["state"], dtype=object)
            rows = [given] * self.num_envs if given.ndim == 1 else list(given)
            if len(rows) != self.num_envs:
                raise ValueError(f"options['state'] must be one state or {self.num_envs} of them, got {len(rows)}")
            for i, row in enumerate(rows):
                if mask[i]:
                    self.states[i] = self.single.check_state(list(row), self.params)
        else:
            self._reset_all(self.rngs, self.states, mask)
        self.elapsed[mask] = 0
        self.resetting[mask] = False
        self._reset_once = True
        return self.states.copy(), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """A step of every env. On MuJoCo, the single env's check (MuJoCo's warnings, bad qpos,
        qvel, qacc) runs on every env only when a cheap one sees a fault: a warning came (MuJoCo
        reports the first of each kind to ``mujoco_backend._WARNINGS``, and the check clears the
        counts) or a state is non-finite or beyond mjMAXVAL. It costs 0.1 ms an env."""
        if not self._reset_once:
            raise gym.error.ResetNeeded("cannot call step() before reset(): the envs have no state yet")
        actions = np.asarray(actions)
        n = self.single_action_space.n
        if actions.shape != (self.num_envs,) or actions.dtype.kind not in "iu":
            raise ValueError(f"actions must be {self.num_envs} integers in [0, {n}), got {actions!r}")
        rewards, ended = np.empty(self.num_envs), np.empty((2, self.num_envs), np.bool_)
        acts = actions.astype(np.int64, copy=False)  # one conversion, for the step and the info
        stepped = ~self.resetting if self.with_info else None  # the others start anew: a reset's info, {}
        bad = self._step_all(
            self.rngs,
            self.states,
            acts,
            int(n),
            self._backend.p,
            self.max_episode_steps or 0,
            self.elapsed,
            self.resetting,
            rewards,
            ended,
        )
        if bad >= 0:
            raise ValueError(
                f"actions must be {self.num_envs} integers in [0, {n}), got {actions[bad]!r} for env {bad}"
            )
        if self._warnings is not None and (self._warnings or not np.all(np.abs(self.states) <= self._maxval)):
            self._backend.check()  # the single env's check, where the cheap one saw a fault
        info = {} if stepped is None else self._info(acts, ended[0], stepped)
        return self.states.copy(), rewards, ended[0], ended[1], info

    def _info(self, actions: np.ndarray, terminated: np.ndarray, stepped: np.ndarray) -> dict[str, np.ndarray]:
        """The single env's info of every env that stepped, as ``SyncVectorEnv`` gathers it: per
        name an array (0, False or None where an env did not step) and ``_name``, the mask."""
        if not stepped.any():
            return {}
        out, every = {}, stepped.all()
        for name, values in self.single.infos(self.states, actions, terminated, self._backend.params).items():
            if not every:
                values[~stepped] = None if values.dtype == object else 0
            out[name], out[f"_{name}"] = values, stepped.copy()
        return out

    def render(self) -> tuple[Any, ...] | None:
        """A frame of every env (``rgb_array``), drawn by one env's renderer from each state."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' to gym.make_vec")
            return None
        frames = []
        for state in self.states:
            self._one.state = state.copy()
            frames.append(self._one.render())
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        self._one.close()


class CartPoleVectorEnv(PhysicsVectorEnv):
    """``num_envs`` cart-poles of Example 3 (Eqs. 13-16), stepped together."""

    single = CartPoleEnv

    def __init__(
        self,
        num_envs: int,
        physics: str = "equations",
        params: CartPoleParams | None = None,
        max_episode_steps: int | None = None,
        integrator: str = "explicit",
        render_mode: str | None = None,
        info: bool = True,
    ) -> None:
        super().__init__(num_envs, physics, params, max_episode_steps, integrator, render_mode, info)


class MountainCarVectorEnv(PhysicsVectorEnv):
    """``num_envs`` mountain cars of Example 2 (Eq. 12), stepped together."""

    single = MountainCarEnv

    def __init__(
        self,
        num_envs: int,
        physics: str = "equations",
        params: MountainCarParams | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        info: bool = True,
    ) -> None:
        super().__init__(num_envs, physics, params, max_episode_steps, render_mode=render_mode, info=info)
