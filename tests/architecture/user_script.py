"""The README's Python snippets as a user's script: `mypy --strict` must accept it."""

from __future__ import annotations

import gymnasium as gym

import bqlmj  # noqa: F401  # registers the ids
from bqlmj.discretize import BoxDiscretizer, GridDiscretizer
from bqlmj.results import load, load_curves
from bqlmj.train import Sweep, run


def main() -> None:
    env = gym.make("bqlmj/CartPole-v0", physics="mujoco", render_mode="rgb_array", width=640, height=480)
    obs, info = env.reset(seed=0, options={"state": [0.0, 0.0, 0.05, 0.0]})
    frame = env.render()
    boxes = BoxDiscretizer(env)
    cell, _ = boxes.reset(seed=0)
    grid = GridDiscretizer(gym.make("bqlmj/MountainCar-v0"))
    sweep: Sweep = run("cliffwalk", methods=["q", "bq-q"], runs=2, out="runs/cliff", episodes=20)
    runs, curves = load(sweep.out), load_curves(sweep.out)
    print(obs, info, frame, cell, grid, runs, curves, sweep.frame, sweep.curves, len(sweep.rows))
