"""One learning run of a method on a task under the task's protocol (``Protocol.run``).

The protocols of Section 4 live with their tasks (``bqlmj/tasks/``): cliff walking's 300
goal arrivals and 49-cell test, the mountain car's shared starts and test, the cart-pole's
trials until one balances. ``Learner`` holds a run's tables and runs its phases through the
compiled loop; ``run`` is one run, returning the task's metrics.

Every run takes its random stream from ``SeedSequence(seed, spawn_key=(run,))``, so
any run can be recomputed alone. ``time_s`` is the run's wall time and is the only
value that differs between repetitions.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from bqlmj import tasks
from bqlmj.config import Config
from bqlmj.kernel import (
    ALL_EPISODES,
    FAULT,
    FAULT_STEP,
    FAULT_STOPPED,
    FAULTS,
    STOP,
    TRACE_EXTRA,
    Phase,
    PhaseSpec,
    Run,
    build,
)
from bqlmj.methods.backward import memory, replay_params
from bqlmj.tasks import Task

if TYPE_CHECKING:
    from bqlmj.methods import Method
    from bqlmj.record import Recorder

CHUNK = 64  # episodes per compiled call: ~0.2 s of MuJoCo cart-pole at most between checks


def make_task(cfg: Config) -> Task:
    """The task's compiled functions under the configuration's settings that the task reads
    (``tasks.reads``: the cliff walk none, the cart-pole its physics, model file, integrator,
    variant and angle unit)."""
    reads = tasks.reads(cfg.spec)
    return cfg.spec.physics.compiled(**{n: cfg.physics_variant if n == "variant" else getattr(cfg, n) for n in reads})


def task_key(cfg: Config) -> tuple[Any, ...]:
    """The task and what ``make_task`` reads of a configuration (runs sharing it share a task)."""
    return (cfg.task, *(getattr(cfg, n) for n in tasks.reads(cfg.spec)))


def run_rng(seed: int, run: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run,)))


class Learner:
    """A method's tables and scratch memory for one run; runs its phases."""

    cfg: Config
    task: Task
    rng: np.random.Generator  # the run's own stream
    recorder: Recorder | None
    progress: Callable[[int], None] | None  # hears the learning episodes done so far
    method: Method
    run: Run  # the run's tables, parameters and scratch memory, as the compiled loop takes them
    kernel: Any  # the compiled loop of this task, method and backward choice (kernel.build)
    backward: bool
    no_trace: np.ndarray
    learned: int  # learning episodes run so far: the test phase acts at the last one's T

    def __init__(
        self,
        cfg: Config,
        task: Task,
        rng: np.random.Generator,
        recorder: Recorder | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> None:
        self.cfg, self.task, self.rng, self.recorder, self.progress = cfg, task, rng, recorder, progress
        self.method, backward = cfg.algorithm, cfg.backward
        hp = self.method.params(cfg)
        self.run = Run(
            state=np.zeros(task.state_dim),
            Q=np.full((task.n_states, task.n_actions), cfg.q_init),
            hp=hp,
            ms=self.method.new_state(hp, task.n_states),
            M=memory(cfg.max_steps if backward else 0),
            replay=replay_params(cfg),
            status=np.zeros(2, np.int64),
            stop=STOP,
        )
        self.kernel = build(task, self.method, backward)
        self.backward = backward
        self.no_trace = np.zeros((0, task.state_dim + TRACE_EXTRA))
        self.learned = 0

    @property
    def Q(self) -> np.ndarray:
        return self.run.Q

    def phase(
        self,
        kind: str,
        n: int,
        starts: np.ndarray | None = None,
        learn: bool = True,
        max_steps: int | None = None,
        rule: int = ALL_EPISODES,
        target: int = 0,
    ) -> Phase:
        """Up to n episodes (see ``_loop.run_phase``), compiled in chunks of at most CHUNK
        episodes so that Python (Ctrl-C, SIGTERM) gets control back often; recorded episodes
        are traced one at a time. Raises NumericalFault, Stopped or the physics' fault."""
        t, max_steps = self.task, max_steps or self.cfg.max_steps
        if learn and self.backward and self.run.M.s.shape[0] < max_steps:  # Eq. (10)'s record holds an episode
            self.run = self.run._replace(M=memory(max_steps))
        starts = self.no_trace[:, : t.state_dim] if starts is None else starts
        out = Phase(np.zeros(n, np.int64), np.zeros(n), np.zeros(n, np.bool_))
        rec = self.recorder
        wanted = sorted(e for e in set(rec.wants(kind, n)) if e < n) if rec is not None else []
        explore = learn or self.cfg.test_policy == "boltzmann"
        ph = PhaseSpec(
            learn, explore, max_steps, rule, target, self.method.temperature(self.run.hp, max(self.learned - 1, 0))
        )
        k, count, over = 0, 0, False
        while k < n and not over:
            traced = rec is not None and bool(wanted) and wanted[0] == k
            end = k + 1 if traced else min(n, k + CHUNK, wanted[0] if wanted else n)
            trace = np.zeros((rec.rows(max_steps), t.state_dim + TRACE_EXTRA)) if traced and rec else self.no_trace
            start = k
            k, count, over = self.kernel.run_phase(self.run, self.rng, t.p, ph, starts, k, end, count, out, trace)
            status = self.run.status
            if status[FAULT] == FAULT_STOPPED:
                raise Stopped(f"stopped in {kind} episode {k - 1}")
            if status[FAULT]:
                raise NumericalFault(
                    f"non-finite {FAULTS[int(status[FAULT])]} in {kind} episode {k - 1}, step {int(status[FAULT_STEP])}"
                )
            if t.backend is not None:
                t.backend.check()
            if learn and self.progress is not None:
                self.progress(self.learned + k)
            if traced and rec is not None:
                wanted.pop(0)
                rec.episode(
                    kind, start, trace[: min(out.steps[start], trace.shape[0])], self, int(out.steps[:start].sum())
                )
        result = Phase(out.steps[:k], out.returns[:k], out.terminated[:k])
        if learn:
            self.learned += k
        if self.recorder is not None:
            self.recorder.phase(kind, result, self)
        return result


class NumericalFault(ArithmeticError):
    """A state, reward, Q-value or temperature became NaN or infinite."""


class Stopped(Exception):
    """The run was stopped from outside (``kernel.STOP``): Ctrl-C or SIGTERM."""


def run(
    cfg: Config,
    run_index: int,
    seed: int,
    task: Task | None = None,
    recorder: Recorder | None = None,
    curve: bool = False,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """One run of ``cfg`` under its task's protocol; returns the task's metrics.

    With ``curve`` the result also holds ``curve``: the length of every learning episode
    (cart-pole: every trial).

    ``recorder``, if given, names the episodes to trace (``recorder.wants(kind, n)``,
    kind "learn" or "test"), sizes their traces (``recorder.rows(max_steps)``) and
    receives them (``recorder.episode(kind, episode, trace, learner)``) and each phase's
    results (``recorder.phase(kind, phase, learner)``). ``progress(episodes)``, if given,
    hears the learning episodes done so far after each compiled chunk.
    """
    spec = cfg.spec
    task = (task or make_task(cfg)).for_run(seed, run_index)
    learner = Learner(cfg, task, run_rng(seed, run_index), recorder, progress)
    t0 = time.perf_counter()
    try:
        result, learn = spec.protocol.run(cfg, learner)
    except (NumericalFault, RuntimeError) as e:  # MuJoCoWarning is a RuntimeError
        raise type(e)(f"{cfg.method} run {run_index} (seed {seed}): {e}") from None
    result["time_s"] = time.perf_counter() - t0
    out = {k: result[k] for k in spec.protocol.metrics}
    if curve:
        out["curve"] = learn.steps.tolist()
    return out
