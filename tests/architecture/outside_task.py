"""A task written outside the package, whole in this one file: a 5-cell chain (move left or
right; leaving the right end pays 1), with its own defaults and a setting of its own
(``chain_start``, the cell its test episode starts from).

``tasks.register(SPEC)`` is all it takes for ``train chain`` to run it (tests/architecture/test_layout.py)."""

import numpy as np

from bqlmj.settings import Setting
from bqlmj.tasks import TEST_MAX_STEPS, Defaults, Physics, Presentation, Protocol, Task, TaskSpec, TrainDefaults
from tests.learning.test_learners import N_CHAIN, chain_observe, chain_reset, chain_step

START = Setting("chain_start", 0, "the cell the test episode starts from", within=f"0..{N_CHAIN - 1}")


def protocol(cfg, learner):
    learn = learner.phase("learn", cfg.episodes)
    start = np.full((1, 1), float(cfg.chain_start))
    test = learner.phase("test", 1, starts=start, learn=False, max_steps=cfg.test_max_steps)
    return {"LE": float(learn.steps.mean()), "TS": int(test.steps[0])}, learn


def compiled():
    return Task("chain", chain_step, np.zeros(1), chain_observe, chain_reset, N_CHAIN, 2, 1)


SPEC = TaskSpec(
    name="chain",
    title="a 5-cell chain",
    physics=Physics(dt=1.0, state_names=("cell",), n_states=N_CHAIN, n_actions=2, compiled=compiled),
    protocol=Protocol(
        run=protocol,
        metrics=("LE", "TS", "time_s"),
        meanings={"LE": "mean steps", "TS": "test steps", "time_s": "s"},
        settings=(START, TEST_MAX_STEPS),
    ),
    presentation=Presentation(
        draw_scene=lambda rec, path, indexes, states: None, draw_policy=lambda rec, path, Q: None
    ),
    defaults=Defaults(
        paper=dict(gamma=0.9, alpha_b=0.5, gamma_b=0.9, alpha={}),
        choices=dict(episodes=200, max_steps=100, test_max_steps=20, t0=0.5, t_decay=1.0),
        train=TrainDefaults(methods=("q", "bq-q"), runs=3, record_every=50, physics="equations"),
    ),
)
