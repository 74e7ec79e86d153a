"""State quantizers that turn the continuous tasks into tabular ones.

- ``box162``: the 162 boxes of Barto, Sutton & Anderson (1983) for the cart-pole, with
  the index of Sutton's ``pole.c`` ``get_box``: ``ix + 3*ixdot + 9*itheta + 54*ithetadot``,
  every comparison a strict ``<``. The failure band itself (|theta| > 12 deg, |x| > 2.4 m)
  is not a box here: a failed state is terminal and its value never read, so it gets the
  box of its nearest interior cell instead of pole.c's -1.
- ``grid11``: the mountain car's 11 x 11 uniform grid over x in [-1.2, 0.5] and
  v in [-0.07, 0.07]; each axis is split into 11 equal half-open bins [lo, hi) except
  the last, which is closed, so x = 0.5 and v = 0.07 fall in bin 10. Index ``11*ix + iv``.

Each is a numba function of the raw state, called by the compiled learning loop,
and a Gymnasium observation wrapper for use with any agent.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from bqlmj._jit import hot

ONE_DEG, SIX_DEG, FIFTY_DEG = math.radians(1.0), math.radians(6.0), math.radians(50.0)
N_BOXES = 162


@hot
def box162(state: np.ndarray) -> int:
    """Barto's box of the cart-pole state (x, x_dot, theta, theta_dot) in SI units."""
    return box_index(state[0], state[1], state[2], state[3])


@hot
def box162_degrees(state: np.ndarray) -> int:
    """The box of a state whose theta, theta_dot are in degrees (the "degrees" reading)."""
    return box_index(state[0], state[1], math.radians(state[2]), math.radians(state[3]))


@hot
def box_index(x: float, x_dot: float, theta: float, theta_dot: float) -> int:
    """pole.c's get_box: ix + 3 ixdot + 9 itheta + 54 ithetadot, angles in radians."""
    if x < -0.8:
        box = 0
    elif x < 0.8:
        box = 1
    else:
        box = 2
    if x_dot < -0.5:
        pass
    elif x_dot < 0.5:
        box += 3
    else:
        box += 6
    if theta < -SIX_DEG:
        pass
    elif theta < -ONE_DEG:
        box += 9
    elif theta < 0.0:
        box += 18
    elif theta < ONE_DEG:
        box += 27
    elif theta < SIX_DEG:
        box += 36
    else:
        box += 45
    if theta_dot < -FIFTY_DEG:
        pass
    elif theta_dot < FIFTY_DEG:
        box += 54
    else:
        box += 108
    return box


GRID_N = 11
GRID_LO = np.array([-1.2, -0.07])
GRID_HI = np.array([0.5, 0.07])
N_GRID = GRID_N * GRID_N


@hot
def grid_bin(value: float, lo: float, hi: float, n: int) -> int:
    """Bin of ``value`` among n equal bins of [lo, hi]; both end points included."""
    i = int(math.floor((value - lo) / (hi - lo) * n))
    return min(n - 1, max(0, i))


@hot
def grid11(state: np.ndarray) -> int:
    """The 11 x 11 cell of the mountain-car state (x, v)."""
    ix = grid_bin(state[0], GRID_LO[0], GRID_HI[0], GRID_N)
    iv = grid_bin(state[1], GRID_LO[1], GRID_HI[1], GRID_N)
    return GRID_N * ix + iv


class _Quantize(gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """The tabular index of a state; only on an env whose observations are that task's
    state vector (``dim`` numbers: bqlmj's env under any physics, or Gymnasium's own)."""

    task: str
    dim: int

    def __init__(self, env: gym.Env[Any, Any], fn: Callable[[np.ndarray], int], n: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        if not isinstance(env.observation_space, gym.spaces.Box) or env.observation_space.shape != (self.dim,):
            raise ValueError(
                f"{type(self).__name__} quantizes the {self.task}'s {self.dim}-dimensional state; "
                f"got {env.unwrapped} with observations {env.observation_space}"
            )
        self._fn = fn
        self.observation_space = gym.spaces.Discrete(n)

    def observation(self, observation: Any) -> int:
        return int(self._fn(np.asarray(observation, dtype=np.float64)))


class BoxDiscretizer(_Quantize):
    """Observation wrapper: the cart-pole state becomes its box in ``Discrete(162)``."""

    task: str = "cartpole"
    dim: int = 4

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env, box162, N_BOXES)


class GridDiscretizer(_Quantize):
    """Observation wrapper: the mountain-car state becomes its cell in ``Discrete(121)``."""

    task: str = "mountaincar"
    dim: int = 2

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env, grid11, N_GRID)
