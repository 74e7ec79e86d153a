"""The paper's three tasks: dynamics as compiled functions and Gymnasium environments."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class PhysicsEnv(gym.Env):
    """What the cart-pole and mountain-car environments share: a float64 state vector that
    the chosen physics backend advances in place, and resets from the task's own compiled
    ``reset`` or from ``options={"state": ...}`` checked by the task's ``check_state``."""

    metadata = {"render_modes": []}
    task: str
    n_actions: int

    def __init__(self, physics: str, params, observation_space: gym.spaces.Box):
        from bqlmj.physics import backend

        self.params = params
        self.backend = backend(self.task, physics, params)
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
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in [0, {self.n_actions}), got {action!r}")
        reward, terminated = self.backend.step(self.state, int(action))
        return self.state.copy(), float(reward), bool(terminated), False, self.info(int(action))
