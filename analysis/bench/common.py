"""What the bench modes share: bqlmj's own runs timed (steps/s, compile excluded)."""

from __future__ import annotations

from bqlmj.config import default_config
from bqlmj.learner import make_task, run


def run_steps(cfg, r: dict) -> int:
    """All steps of a finished run (its learning and test phases), from its metrics."""
    if cfg.task == "cartpole":
        return r["steps"]
    reached = r["success"] * (r["TLE"] if r["success"] else 0.0)
    test = cfg.test_episodes * (reached + (1.0 - r["success"]) * cfg.test_max_steps)
    return int(round(r["LE"] * cfg.episodes + test))


def bqlmj_rate(method: str, seconds: float, physics="equations", task="cartpole", **kw) -> float:
    """steps/s of bqlmj's runs of ``method`` on ``task`` (compile excluded; runs 0, 1, ... until
    ``seconds`` are spent)."""
    cfg = default_config(task, method, physics=physics, **kw)
    t = make_task(cfg)
    run(cfg.replace(episodes=1, max_steps=2), 0, 0, t)  # compile
    steps, spent, k = 0, 0.0, 0
    while spent < seconds:
        r = run(cfg, k, 0, t)
        steps, spent, k = steps + run_steps(cfg, r), spent + r["time_s"], k + 1
    return steps / spent
