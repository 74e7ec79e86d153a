"""The paper's experiments (Section 4): one learning run and its metrics per task.

- Cliff walking (Example 1): learn until 300 arrivals at the goal, each episode from a
  random start cell; then one greedy episode from each of the 49 cells, cut at 40 steps.
  Metrics: LE (mean steps per learning episode), cumulative (mean return per learning
  episode), TS (total test steps; failed test episodes count 40), success (share of
  test episodes reaching the goal), P_steps (steps of the test episode from the paper's
  start P, the bottom-left cell: 13 on the optimal path, 40 when it does not arrive).
- Mountain car (Example 2): 300 learning and 40 test starts drawn once from
  ``protocol_seed`` and shared by every method and run; episodes cut at 2500 steps.
  Metrics: LE, cumulative, TLE (mean length of the greedy test episodes that reach the
  goal: CHOICE, the paper's values are only consistent with excluding failures),
  success (share of test episodes reaching the goal).
- Cart-pole (Example 3): up to 5000 trials, each from a random start; the run succeeds
  on the first trial that balances 120,000 steps. Metrics: trials (number of trials up
  to and including the successful one; 5000 for a failed run), failed, steps (all
  steps of the run).

Every run takes its random stream from ``SeedSequence(seed, spawn_key=(run,))``, so
any run can be recomputed alone. ``time_s`` is the run's wall time and is the only
value that differs between repetitions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from bqlmj import discretize, methods
from bqlmj.config import Config
from bqlmj.loop import (ALL_EPISODES, FAULT, FAULT_STEP, FAULT_STOPPED, FAULTS, STOP, TRACE_EXTRA, UNTIL_SURVIVAL,
                        UNTIL_TERMINATIONS, Phase, PhaseSpec, Run, kernel)
from bqlmj.methods.backward import Replay, memory
from bqlmj.tasks import cartpole, cliffwalk, mountaincar

CHUNK = 64  # episodes per compiled call: ~0.2 s of MuJoCo cart-pole at most between checks

METRICS = {
    "cliffwalk": ("LE", "cumulative", "TS", "success", "P_steps", "time_s"),
    "mountaincar": ("LE", "cumulative", "TLE", "success", "time_s"),
    "cartpole": ("trials", "failed", "steps", "time_s"),
}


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
    keepalive: Any = None  # the physics backend that p points into


def make_task(name: str, physics: str = "equations", model_file: str = "", angle_unit: str = "rad",
              integrator: str = "explicit") -> Task:
    if name == "cliffwalk":
        return Task(name, cliffwalk.step, cliffwalk.PARAMS, cliffwalk.observe, cliffwalk.reset,
                    cliffwalk.N_CELLS, cliffwalk.N_ACTIONS, 2)
    from bqlmj.physics import backend

    if name == "mountaincar":
        b = backend(name, physics, mountaincar.MountainCarParams(), model_file)
        return Task(name, b.step_fn, b.p, discretize.grid11, mountaincar.reset, discretize.N_GRID,
                    mountaincar.N_ACTIONS, 2, b)
    if name == "cartpole" and angle_unit == "deg":
        p = cartpole.CartPoleParams().as_array("deg")
        return Task(name, cartpole.step_degrees, p, discretize.box162_degrees, cartpole.reset_degrees,
                    discretize.N_BOXES, cartpole.N_ACTIONS, 4)
    if name == "cartpole":
        b = backend(name, physics, cartpole.CartPoleParams(), model_file, integrator)
        return Task(name, b.step_fn, b.p, discretize.box162, cartpole.reset, discretize.N_BOXES,
                    cartpole.N_ACTIONS, 4, b)
    raise ValueError(f"unknown task {name!r}")


def task_key(cfg: Config) -> tuple:
    """What ``make_task`` needs of a configuration (runs sharing it share a task)."""
    return cfg.task, cfg.physics, cfg.model_file, cfg.angle_unit, cfg.integrator


def run_rng(seed: int, run: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run,)))


def mountaincar_starts(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The shared learning and test starts, drawn once from ``protocol_seed``."""
    rng = np.random.default_rng(cfg.protocol_seed)
    starts = np.zeros((cfg.episodes + cfg.test_episodes, 2))
    draw = mountaincar.STARTS[cfg.starts]
    for row in starts:
        draw(rng, row)
    return starts[: cfg.episodes], starts[cfg.episodes:]


class Learner:
    """A method's tables and scratch memory for one run; runs its phases."""

    def __init__(self, cfg: Config, task: Task, rng: np.random.Generator, recorder=None):
        self.cfg, self.task, self.recorder = cfg, task, recorder
        self.method, backward = methods.get(cfg.method)
        hp = self.method.params(cfg)
        self.run = Run(state=np.zeros(task.state_dim), Q=np.full((task.n_states, task.n_actions), cfg.q_init), hp=hp,
                       ms=self.method.new_state(hp, task.n_states), M=memory(cfg.max_steps if backward else 0),
                       replay=Replay(cfg.alpha_b, cfg.gamma_b, cfg.replay_cutoff), rng=rng,
                       w=np.empty(task.n_actions), status=np.zeros(2, np.int64), stop=STOP)
        self.kernel = kernel(task.step, task.observe, task.reset, self.method, backward)
        self.backward = backward
        self.no_trace = np.zeros((0, task.state_dim + TRACE_EXTRA))
        self.learned = 0  # learning episodes run so far: the test phase acts at the last one's T

    @property
    def Q(self) -> np.ndarray:
        return self.run.Q

    def phase(self, kind: str, n: int, starts=None, learn=True, max_steps=None, rule=ALL_EPISODES,
              target=0) -> Phase:
        """Up to n episodes (see ``_kernel.run_phase``), compiled in chunks of at most CHUNK
        episodes so that Python (Ctrl-C, SIGTERM) gets control back often; recorded episodes
        are traced one at a time. Raises NumericalFault, Stopped or the physics' fault."""
        t, max_steps = self.task, max_steps or self.cfg.max_steps
        if learn and self.backward and self.run.M.s.shape[0] < max_steps:  # Eq. (10)'s record holds an episode
            self.run = self.run._replace(M=memory(max_steps))
        starts = self.no_trace[:, :t.state_dim] if starts is None else starts
        out = Phase(np.zeros(n, np.int64), np.zeros(n), np.zeros(n, np.bool_))
        wanted = sorted(e for e in set(self.recorder.wants(kind, n)) if e < n) if self.recorder else []
        explore = learn or self.cfg.test_policy == "boltzmann"
        ph = PhaseSpec(learn, explore, max_steps, rule, target,
                       self.method.temperature(self.run.hp, max(self.learned - 1, 0)))
        k, count, over = 0, 0, False
        while k < n and not over:
            traced = bool(wanted) and wanted[0] == k
            end = k + 1 if traced else min(n, k + CHUNK, wanted[0] if wanted else n)
            trace = np.zeros((self.recorder.rows(max_steps), t.state_dim + TRACE_EXTRA)) if traced else self.no_trace
            start = k
            k, count, over = self.kernel.run_phase(self.run, t.p, ph, starts, k, end, count, out, trace)
            status = self.run.status
            if status[FAULT] == FAULT_STOPPED:
                raise Stopped(f"stopped in {kind} episode {k - 1}")
            if status[FAULT]:
                raise NumericalFault(f"non-finite {FAULTS[int(status[FAULT])]} in {kind} episode {k - 1}, "
                                     f"step {int(status[FAULT_STEP])}")
            if t.keepalive is not None:
                t.keepalive.check()
            if traced:
                wanted.pop(0)
                self.recorder.episode(kind, start, trace[: min(out.steps[start], trace.shape[0])], self)
        result = Phase(out.steps[:k], out.returns[:k], out.terminated[:k])
        if learn:
            self.learned += k
        if self.recorder is not None:
            self.recorder.phase(kind, result, self)
        return result


class NumericalFault(ArithmeticError):
    """A state, reward, Q-value or temperature became NaN or infinite."""


class Stopped(Exception):
    """The run was stopped from outside (``loop.STOP``): Ctrl-C or SIGTERM."""


def run(cfg: Config, run_index: int, seed: int, task: Task | None = None, recorder=None, curve=False) -> dict:
    """One run of ``cfg`` under its task's protocol; returns the task's METRICS.

    With ``curve`` the result also holds ``curve``: the length of every learning episode
    (cart-pole: every trial).

    ``recorder``, if given, names the episodes to trace (``recorder.wants(kind, n)``,
    kind "learn" or "test"), sizes their traces (``recorder.rows(max_steps)``) and
    receives them (``recorder.episode(kind, episode, trace, learner)``).
    """
    task = task or make_task(*task_key(cfg))
    learner = Learner(cfg, task, run_rng(seed, run_index), recorder)
    t0 = time.perf_counter()
    try:
        result, learn = PROTOCOLS[cfg.task](cfg, learner)
    except (NumericalFault, RuntimeError) as e:  # MuJoCoWarning is a RuntimeError
        raise type(e)(f"{cfg.method} run {run_index} (seed {seed}): {e}") from None
    result["time_s"] = time.perf_counter() - t0
    out = {k: result[k] for k in METRICS[cfg.task]}
    if curve:
        out["curve"] = learn.steps.tolist()
    return out


def cliffwalk_protocol(cfg: Config, learner: Learner) -> dict:
    # The learning phase ends at the 300th goal arrival; an episode cut off by max_steps
    # is not an arrival; at most 10x as many episodes as arrivals are run.
    learn = learner.phase("learn", 10 * cfg.episodes, rule=UNTIL_TERMINATIONS, target=cfg.episodes)
    return {"LE": float(learn.steps.mean()), "cumulative": float(learn.returns.mean()),
            **cliffwalk_test(cfg, learner)}, learn


def cliffwalk_test(cfg: Config, learner: Learner) -> dict:
    """The test phase of Example 1 on the learner's current Q: TS, success and P_steps."""
    starts = np.repeat(cliffwalk.START_ARRAY[:, None], 2, axis=1)
    test = learner.phase("test", len(starts), starts=starts, learn=False, max_steps=cfg.test_max_steps)
    p_steps = int(test.steps[cliffwalk.START_CELLS.index(cliffwalk.BOTTOM_LEFT)])
    return {"TS": int(test.steps.sum()), "success": float(test.terminated.mean()), "P_steps": p_steps}


def mountaincar_protocol(cfg: Config, learner: Learner) -> dict:
    learn_starts, test_starts = mountaincar_starts(cfg)
    learn = learner.phase("learn", cfg.episodes, starts=learn_starts)
    test = learner.phase("test", cfg.test_episodes, starts=test_starts, learn=False,
                         max_steps=cfg.test_max_steps)
    reached = test.steps[test.terminated]
    return {"LE": float(learn.steps.mean()), "cumulative": float(learn.returns.mean()),
            "TLE": float(reached.mean()) if reached.size else float("nan"),
            "success": float(test.terminated.mean()) if test.steps.size else float("nan")}, learn


def cartpole_protocol(cfg: Config, learner: Learner) -> dict:
    trials = learner.phase("learn", cfg.episodes, rule=UNTIL_SURVIVAL)
    failed = bool(trials.terminated[-1])
    return {"trials": int(trials.steps.size), "failed": int(failed), "steps": int(trials.steps.sum())}, trials


PROTOCOLS = {"cliffwalk": cliffwalk_protocol, "mountaincar": mountaincar_protocol,
             "cartpole": cartpole_protocol}
