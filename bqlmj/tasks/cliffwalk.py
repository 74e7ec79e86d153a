"""Cliff walking, Example 1 of Wang, Li & Lin (2013) (after Sutton & Barto 1998, Ex. 6.6).

A 12 x 5 grid: cell index ``row * 12 + col``, row 0 at the top, row 4 at the bottom.
The goal G is the bottom-right cell (4, 11); the cliff is (4, 1) .. (4, 10). Actions
0 north, 1 east, 2 south, 3 west; a move off the grid leaves the agent in place.
Rewards: +10 on reaching G (the episode ends), -10 on stepping into the cliff (the
agent is sent back to the episode's starting cell and the episode goes on), -1 for
every other step. Episodes start in any of the 49 cells that are neither cliff nor
goal. Unlike Sutton & Barto's 4 x 12 version, the paper's grid has 5 rows, +10 at
the goal and random starts.

The compiled state is the float64 pair (cell, start cell): the start is part of the
state because the cliff sends the agent back to it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from bqlmj._jit import hot
from bqlmj.tasks import valid_action

N_COLS, N_ROWS = 12, 5
N_CELLS = N_COLS * N_ROWS
N_ACTIONS = 4
GOAL = (N_ROWS - 1) * N_COLS + N_COLS - 1  # (4, 11)
CLIFF = tuple((N_ROWS - 1) * N_COLS + c for c in range(1, N_COLS - 1))  # (4, 1..10)
START_CELLS = tuple(c for c in range(N_CELLS) if c != GOAL and c not in CLIFF)  # 49 cells
BOTTOM_LEFT = (N_ROWS - 1) * N_COLS  # the paper's test start P
#                     north east south west
MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.int64)
REWARD_GOAL, REWARD_CLIFF, REWARD_STEP = 10.0, -10.0, -1.0
PARAMS = np.array([REWARD_GOAL, REWARD_CLIFF, REWARD_STEP])


@hot
def is_cliff(cell):
    return cell // N_COLS == N_ROWS - 1 and 0 < cell % N_COLS < N_COLS - 1


@hot
def step(state, action, p):
    """One move in place on state = (cell, start cell); returns (reward, terminated)."""
    cell = int(state[0])
    row = min(N_ROWS - 1, max(0, cell // N_COLS + MOVES[action, 0]))
    col = min(N_COLS - 1, max(0, cell % N_COLS + MOVES[action, 1]))
    cell = row * N_COLS + col
    if cell == GOAL:
        state[0] = cell
        return p[0], True
    if is_cliff(cell):
        state[0] = state[1]
        return p[1], False
    state[0] = cell
    return p[2], False


@hot
def observe(state):
    """The tabular state is the cell itself."""
    return int(state[0])


START_ARRAY = np.array(START_CELLS, dtype=np.float64)


@hot
def reset(rng, state):
    """A uniformly random start among the 49 cells that are neither cliff nor goal, in place."""
    cell = START_ARRAY[int(rng.random() * START_ARRAY.shape[0])]
    state[0] = cell
    state[1] = cell


def shortest_path_length(cell: int) -> int:
    """Fewest steps from ``cell`` to the goal avoiding the cliff (breadth-first search)."""
    frontier, seen, dist = [cell], {cell}, 0
    while frontier:
        if GOAL in frontier:
            return dist
        nxt = []
        for c in frontier:
            state = np.array([c, c], dtype=np.float64)
            for a in range(N_ACTIONS):
                state[0] = c
                step(state, a, PARAMS)
                n = int(state[0])
                if n not in seen and not is_cliff(n):
                    seen.add(n)
                    nxt.append(n)
        frontier, dist = nxt, dist + 1
    raise ValueError(f"no path from {cell}")


class CliffWalkEnv(gym.Env):
    """Cliff walking of Wang, Li & Lin (2013), Example 1.

    ## Description
    Walk from a start cell to the goal in the bottom-right corner of a 12 x 5 grid
    without stepping into the cliff along the bottom row.

    ## Action Space
    ``Discrete(4)``: 0 north, 1 east, 2 south, 3 west.

    ## Observation Space
    ``Discrete(60)``: the cell ``row * 12 + col``, row 0 at the top.

    ## Rewards
    +10 on reaching the goal, -10 on stepping into the cliff, -1 otherwise.

    ## Starting State
    A uniformly random cell among the 49 that are neither cliff nor goal; or exactly
    ``options={"state": cell}``. A step into the cliff returns the agent to this cell.

    ## Episode End
    Terminated at the goal. The cliff does not end the episode. No time limit is
    registered (the paper's learning episodes run until the goal).

    ## Arguments
    None.
    """

    metadata = {"render_modes": []}

    def __init__(self):
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self.observation_space = gym.spaces.Discrete(N_CELLS)
        self.state = np.zeros(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = np.zeros(2)
        if options and "state" in options:
            cell = options["state"]
            if isinstance(cell, bool) or not isinstance(cell, (int, np.integer)) or cell not in START_CELLS:
                raise ValueError(f"cliff-walk start must be a cell index in 0..59 that is neither cliff nor goal, got {cell!r}")
            self.state = np.array([cell, cell], dtype=np.float64)
        else:
            reset(self.np_random, self.state)
        return int(self.state[0]), {}

    def step(self, action):
        action = valid_action(action, N_ACTIONS)
        before = int(self.state[0])
        reward, terminated = step(self.state, action, PARAMS)
        info = {"fell": reward == REWARD_CLIFF, "from": before}
        return int(self.state[0]), float(reward), bool(terminated), False, info
