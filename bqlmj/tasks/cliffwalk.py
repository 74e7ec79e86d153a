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

from typing import TYPE_CHECKING, Any, NamedTuple, Sequence

import gymnasium as gym
import numpy as np

from bqlmj._jit import hot
from bqlmj.settings import Setting
from bqlmj.tasks import (
    MEANINGS,
    TEST_MAX_STEPS,
    Defaults,
    Physics,
    Presentation,
    Protocol,
    TaskSpec,
    TrainDefaults,
    valid_action,
)

if TYPE_CHECKING:  # the floors above that call the task's protocol (types only)
    import rerun as rr

    from bqlmj.config import Config
    from bqlmj.learner import Learner, Phase
    from bqlmj.tasks import Task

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


class Constants(NamedTuple):
    """The rewards the compiled step reads, by name."""

    reward_goal: float
    reward_cliff: float
    reward_step: float


PARAMS = Constants(REWARD_GOAL, REWARD_CLIFF, REWARD_STEP)


@hot
def is_cliff(cell: int) -> bool:
    return cell // N_COLS == N_ROWS - 1 and 0 < cell % N_COLS < N_COLS - 1


@hot
def step(state: np.ndarray, action: int, p: Constants) -> tuple[float, bool]:
    """One move in place on state = (cell, start cell); returns (reward, terminated)."""
    cell = int(state[0])
    row = min(N_ROWS - 1, max(0, cell // N_COLS + MOVES[action, 0]))
    col = min(N_COLS - 1, max(0, cell % N_COLS + MOVES[action, 1]))
    cell = row * N_COLS + col
    if cell == GOAL:
        state[0] = cell
        return p.reward_goal, True
    if is_cliff(cell):
        state[0] = state[1]
        return p.reward_cliff, False
    state[0] = cell
    return p.reward_step, False


@hot
def observe(state: np.ndarray) -> int:
    """The tabular state is the cell itself."""
    return int(state[0])


START_ARRAY = np.array(START_CELLS, dtype=np.float64)


@hot
def reset(rng: np.random.Generator, state: np.ndarray) -> None:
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


class CliffWalkEnv(gym.Env[int, np.int64]):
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
    ``physics``: ``"equations"`` only (the grid has no physics; accepted so that the three
    envs take the same arguments); ``render_mode``: ``"rgb_array"`` (a numpy image).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}
    render_mode: str | None
    action_space: gym.spaces.Discrete
    observation_space: gym.spaces.Discrete  # type: ignore[assignment]  # its samples are np.int64, the env returns int
    state: np.ndarray  # (cell, the episode's start cell)
    CELL = 32  # pixels per grid cell in rgb_array frames

    def __init__(self, physics: str = "equations", render_mode: str | None = None) -> None:
        from bqlmj.tasks import check_render_mode

        if physics != "equations":
            raise ValueError("the cliff walk has no physics: use physics='equations'")
        self.physics = physics
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self.observation_space = gym.spaces.Discrete(N_CELLS)
        self.state = np.zeros(2)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.state = np.zeros(2)
        if options and "state" in options:
            cell = options["state"]
            if isinstance(cell, bool) or not isinstance(cell, (int, np.integer)) or cell not in START_CELLS:
                raise ValueError(
                    f"cliff-walk start must be a cell index in 0..59 that is neither cliff nor goal, got {cell!r}"
                )
            self.state = np.array([cell, cell], dtype=np.float64)
        else:
            reset(self.np_random, self.state)
        return int(self.state[0]), {}

    def render(self) -> np.ndarray | None:
        """The grid as an RGB array, one CELL-pixel square per cell: cliff red, goal green,
        the start of the episode pale blue, the agent dark blue."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' to gym.make")
            return None
        colors = np.full((N_CELLS, 3), 225, np.uint8)
        colors[list(CLIFF)], colors[GOAL] = (200, 40, 40), (40, 160, 60)
        colors[int(self.state[1])], colors[int(self.state[0])] = (170, 200, 240), (30, 60, 170)
        grid = colors.reshape(N_ROWS, N_COLS, 3)
        frame = np.repeat(np.repeat(grid, self.CELL, axis=0), self.CELL, axis=1)
        frame[:: self.CELL], frame[:, :: self.CELL] = 120, 120  # grid lines
        return frame

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict[str, Any]]:
        action = valid_action(action, N_ACTIONS)
        before = int(self.state[0])
        reward, terminated = step(self.state, action, PARAMS)
        info = {"fell": reward == REWARD_CLIFF, "from": before}
        return int(self.state[0]), float(reward), bool(terminated), False, info


# --- the task: Example 1's protocol and everything the package asks of it --------------------


def protocol(cfg: Config, learner: Learner) -> tuple[dict[str, float], Phase]:
    """Learn until ``episodes`` (300) arrivals at the goal, each episode from a random start
    cell (``learn_starts`` "per-run": every episode from one cell S drawn for the run) (an
    episode cut off by ``max_steps`` is not an arrival; at most 10x as many episodes as arrivals
    are run); then ``test``. Metrics: LE (mean steps per learning episode), cumulative (mean
    return per learning episode), and ``test``'s."""
    from bqlmj.kernel import UNTIL_TERMINATIONS

    n = 10 * cfg.episodes
    starts = None
    if cfg.learn_starts == "per-run":  # S drawn from the run's own stream, before its first episode
        s = np.zeros(2)
        reset(learner.rng, s)
        starts = np.tile(s, (n, 1))
    learn = learner.phase("learn", n, starts=starts, rule=UNTIL_TERMINATIONS, target=cfg.episodes)
    return {"LE": float(learn.steps.mean()), "cumulative": float(learn.returns.mean()), **test(cfg, learner)}, learn


def test(cfg: Config, learner: Learner) -> dict[str, float]:
    """One test episode from each of the 49 cells on the learner's current Q, cut at
    ``test_max_steps`` (40). TS: total test steps (failed episodes count 40); success:
    share reaching the goal; P_steps: steps from the paper's start P, the bottom-left
    cell (13 on the optimal path, 40 when it does not arrive)."""
    cells = np.repeat(START_ARRAY[:, None], 2, axis=1)
    out = learner.phase("test", len(cells), starts=cells, learn=False, max_steps=cfg.test_max_steps)
    p_steps = int(out.steps[START_CELLS.index(BOTTOM_LEFT)])
    return {"TS": int(out.steps.sum()), "success": float(out.terminated.mean()), "P_steps": p_steps}


def compiled() -> Task:
    """The cliff walk's compiled functions: it has one physics, its grid, and reads no setting."""
    from bqlmj.tasks import Task

    return Task("cliffwalk", step, PARAMS, observe, reset, N_CELLS, N_ACTIONS, 2)


ARROWS = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], dtype=np.float32)  # N E S W, image y down


def draw_scene(
    rec: rr.RecordingStream,
    path: str,
    indexes: Sequence[rr.TimeColumn],
    states: np.ndarray,
    last: np.ndarray | None = None,
) -> None:
    """The grid (cliff red, goal green), the agent per step and the episode's path to the cell it
    ends in (``last``; logged at the recorder's current time: the episode's first step)."""
    import rerun as rr

    cells = np.arange(N_CELLS)
    colors = [(200, 40, 40) if c in CLIFF else (40, 160, 60) if c == GOAL else (225, 225, 225) for c in cells]
    rec.log(
        f"{path}/grid",
        rr.Boxes2D(centers=np.c_[cells % N_COLS, cells // N_COLS], sizes=[[0.95, 0.95]] * N_CELLS, colors=colors),
        static=True,
    )
    xy = np.c_[states[:, 0] % N_COLS, states[:, 0] // N_COLS].astype(np.float32)
    rec.send_columns(f"{path}/agent", indexes, rr.Points2D.columns(positions=xy, radii=[0.3] * len(xy)))
    if last is not None:
        xy_path = np.vstack([xy, [[last[0] % N_COLS, last[0] // N_COLS]]]).astype(np.float32)
    else:
        xy_path = xy
    rec.log(f"{path}/path", rr.LineStrips2D([xy_path], colors=[(30, 80, 200)]))  # at the episode's start


def draw_policy(rec: rr.RecordingStream, path: str, Q: np.ndarray) -> None:
    """The greedy action of each start cell as an arrow."""
    import rerun as rr

    cells = np.array(START_CELLS)
    arrows = ARROWS[Q.argmax(axis=1)[cells]]
    rec.log(path, rr.Arrows2D(origins=np.c_[cells % N_COLS, cells // N_COLS] - 0.3 * arrows, vectors=0.6 * arrows))


SPEC = TaskSpec(
    name="cliffwalk",
    title="cliff walking (Example 1)",
    physics=Physics(dt=1.0, state_names=("cell", "start"), n_states=N_CELLS, n_actions=N_ACTIONS, compiled=compiled),
    protocol=Protocol(
        run=protocol,
        metrics=("LE", "cumulative", "TS", "success", "P_steps", "time_s"),
        meanings={
            **MEANINGS,
            "TS": "total steps of the 49 greedy test episodes (a failure counts {test_max_steps})",
            "success": "share of test episodes reaching the goal",
            "P_steps": "test steps from the start P (13: the optimal path)",
        },
        settings=(
            TEST_MAX_STEPS,
            Setting(
                "learn_starts",
                "random",
                'CHOICE: the learning episodes\' "random starting state S": a random cell every episode, or '
                "per-run: one random cell S for all of a run's episodes (the cliff sends the agent back to it)",
                choices=("random", "per-run"),
            ),
        ),
    ),
    presentation=Presentation(
        action_label="move (0 north, 1 east, 2 south, 3 west)",
        draw_scene=draw_scene,
        draw_policy=draw_policy,
        featured_test=START_CELLS.index(BOTTOM_LEFT),  # the test episode from P: Figs. 6-11's path
    ),
    defaults=Defaults(
        paper=dict(
            gamma=0.95,
            alpha_b=0.5,
            gamma_b=0.95,
            alpha={"q": 0.9, "sarsa": 0.5, "adaptive-q": 0.9, "sa-q": 0.5, "eql": 0.9, "esl": 0.9},
        ),
        choices=dict(
            t0=1.0,
            t_decay=0.98,
            t_min=0.01,
            t_low=0.5,
            t_vlow=0.05,
            qtilde_high=10.0,
            dv_width=1.0,
            alpha_max=0.9,
            episodes=300,
            max_steps=100_000,
            test_max_steps=40,
        ),
        train=TrainDefaults(methods=None, runs=100, record_every=50, physics="equations"),
    ),
)
