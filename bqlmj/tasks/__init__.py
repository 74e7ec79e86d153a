"""The paper's three tasks: dynamics as compiled functions and Gymnasium environments."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def real_vector(state, n: int, what: str) -> np.ndarray:
    """``state`` as n finite float64 numbers; ValueError for anything else (bools, complex
    numbers, strings, objects, wrong shapes, NaN or infinity)."""
    raw = np.asarray(state)
    bools = any(isinstance(v, (bool, np.bool_)) for v in np.asarray(state, dtype=object).ravel())  # True in a list of floats
    if bools or raw.dtype.kind not in "iuf" or raw.shape != (n,) or not np.all(np.isfinite(raw)):
        raise ValueError(f"{what} must be {n} finite real numbers, got {state!r}")
    return raw.astype(np.float64)


def valid_action(action, n: int) -> int:
    """``action`` as an int in [0, n); ValueError for bools, floats and the rest."""
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < n:
        raise ValueError(f"action must be an integer in [0, {n}), got {action!r}")
    return int(action)


class PhysicsEnv(gym.Env):
    """What the cart-pole and mountain-car environments share: a float64 state vector that
    the chosen physics backend advances in place, and resets from the task's own compiled
    ``reset`` or from ``options={"state": ...}`` checked by the task's ``check_state``."""

    metadata = {"render_modes": []}
    task: str
    n_actions: int

    def __init__(self, physics: str, params, observation_space: gym.spaces.Box, integrator: str = "explicit"):
        from bqlmj.physics import backend

        self.params = params
        self.backend = backend(self.task, physics, params, integrator=integrator)
        self.action_space = gym.spaces.Discrete(self.n_actions)
        self.observation_space = observation_space
        self.state = np.zeros(observation_space.shape)

    @staticmethod
    def check_state(state, params) -> np.ndarray:
        raise NotImplementedError

    @staticmethod
    def reset_state(rng, state) -> None:
        raise NotImplementedError

    def info(self, action: int) -> dict:
        return {}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if options and "state" in options:
            self.state = self.check_state(options["state"], self.params)
        else:
            self.state = np.zeros(self.observation_space.shape)
            self.reset_state(self.np_random, self.state)
        return self.state.copy(), {}

    def step(self, action):
        action = valid_action(action, self.n_actions)
        reward, terminated = self.backend.step(self.state, action)
        if not np.all(np.isfinite(self.state)):
            raise ValueError(f"the {self.task} state became non-finite ({self.state.tolist()}) in this step: "
                             "the state it started from is beyond what the dynamics can take")
        return self.state.copy(), float(reward), bool(terminated), False, self.info(action)
