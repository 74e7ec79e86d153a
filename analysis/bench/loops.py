"""The default mode: cart-pole Q-learning against a plain Python learner over Gymnasium's
CartPole-v1, the yardsticks, every method, the MuJoCo floor (``floor``) and a recorded run."""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np

from analysis.bench import yardsticks
from analysis.bench.common import bqlmj_rate
from analysis.bench.floor import print_mujoco
from bqlmj import tasks
from bqlmj.config import default_config
from bqlmj.learner import make_task, run, run_rng
from bqlmj.tasks.cartpole import FORCES


def python_box(x, x_dot, theta, theta_dot):
    """pole.c's get_box, in plain Python."""
    one, six, fifty = math.radians(1), math.radians(6), math.radians(50)
    box = 0 if x < -0.8 else 1 if x < 0.8 else 2
    box += 0 if x_dot < -0.5 else 3 if x_dot < 0.5 else 6
    box += (
        0
        if theta < -six
        else 9
        if theta < -one
        else 18
        if theta < 0
        else 27
        if theta < one
        else 36
        if theta < six
        else 45
    )
    box += 0 if theta_dot < -fifty else 54 if theta_dot < fifty else 108
    return box


def python_baseline(seconds: float, T: float, alpha=0.1, gamma=0.99, seed=0) -> float:
    """steps/s of a plain Python Boltzmann Q-learner stepping Gymnasium's CartPole-v1."""
    env = gym.make("CartPole-v1").unwrapped
    env.kinematics_integrator = "euler"
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    Q = np.zeros((162, 5))
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.state = np.array([rng.uniform(-0.5, 0.5), 0.0, rng.uniform(-1, 1) * math.radians(4), 0.0])
        env.steps_beyond_terminated = None
        s = python_box(*env.state)
        for _ in range(120_000):
            q = Q[s]
            w = [math.exp((v - q.max()) / T) for v in q]
            u, acc, a = rng.random() * sum(w), 0.0, 4
            for i, wi in enumerate(w):
                acc += wi
                if u < acc:
                    a = i
                    break
            env.force_mag = abs(FORCES[a])
            _, _, failed, _, _ = env.step(1 if FORCES[a] > 0 else 0)
            s2 = python_box(*env.state)
            target = -10.0 if failed else gamma * Q[s2].max()
            Q[s, a] += alpha * (target - Q[s, a])
            steps += 1
            if failed:
                break
            s = s2
    return steps / (time.perf_counter() - t0)


def yardstick(method: str, seconds: float, seed: int = 0) -> tuple[float, float]:
    """(steps/s of the hand-written loop of ``method`` in ``analysis/bench/yardsticks.py``, steps/s of
    bqlmj's ``method`` through ``learner.run``), on the same runs (same random streams),
    alternating; every run's trial lengths must agree to the trial."""
    cfg = default_config("cartpole", method, physics="equations", integrator="semi-implicit")
    assert cfg.t_decay == 1.0 or cfg.t0 == cfg.t_min, "the yardsticks hold T constant"
    assert not cfg.replay_cutoff and cfg.q_init == 0.0 and cfg.angle_unit == "rad"
    T, task = max(cfg.t_min, cfg.t0), make_task(cfg)
    lengths = np.zeros(cfg.episodes, np.int64)
    mem = yardsticks.memory(cfg.max_steps)

    def hand(rng, trials, max_steps):
        Q = np.zeros((162, 5))
        if method == "q":
            return yardsticks.q_learning(Q, rng, T, cfg.alpha, cfg.gamma, trials, max_steps, lengths)
        return yardsticks.backward_sarsa(
            Q, rng, T, cfg.alpha, cfg.gamma, cfg.alpha_b, cfg.gamma_b, trials, max_steps, lengths, *mem
        )

    hand(run_rng(seed, 0), 1, 2)  # compile
    run(cfg, 0, seed, task)
    hand_t = ours_t = 0.0
    steps, k = 0, 1
    while hand_t + ours_t < 2 * seconds:
        t0 = time.perf_counter()
        n = hand(run_rng(seed, k), cfg.episodes, cfg.max_steps)
        hand_t += time.perf_counter() - t0
        ours = run(cfg, k, seed, task, curve=True)
        ours_t += ours["time_s"]
        assert ours["curve"] == lengths[:n].tolist(), f"{method} run {k}: the yardstick and bqlmj differ"
        steps, k = steps + int(lengths[:n].sum()), k + 1
    return steps / hand_t, steps / ours_t


def recording_cost(task="cliffwalk", method="bq-q"):
    """(unrecorded s, recorded s, recorded steps) of run 0 of ``method`` on ``task``."""
    import tempfile
    from pathlib import Path

    from bqlmj.record import Recorder, open_recording

    t = tasks.make(task)
    cfg = default_config(task, method)
    run(cfg, 0, 0, t)
    plain = min(run(cfg, 0, 0, t)["time_s"] for _ in range(3))
    with tempfile.TemporaryDirectory() as tmp:
        rec = open_recording(Path(tmp) / "bench.rrd")
        rc = Recorder(rec, tasks.get(task), f"{method}/run_0", every=50, last=cfg.episodes - 1)
        t0 = time.perf_counter()
        run(cfg, 0, 0, t, recorder=rc)
        rec.flush()
        recorded = time.perf_counter() - t0
        rec.disconnect()
    return plain, recorded, len(rc.logged)


def print_loops(seconds: float) -> None:
    T = default_config("cartpole", "q").t0
    print(f"cart-pole, 162 boxes, 5 forces, Boltzmann T = {T:g} (constant), one core")
    base = python_baseline(seconds, T)
    print(f"{'plain Python Q-learner over Gymnasium CartPole-v1':<58}{base / 1e3:>10.1f} k steps/s   1x")
    q = bqlmj_rate("q", seconds)
    print(f"{'bqlmj q (numba, equations)':<58}{q / 1e6:>10.2f} M steps/s   {q / base:.0f}x baseline")
    for m in ("q", "bq-sarsa"):
        hand, ours = yardstick(m, seconds)
        print(f"{'yardstick: hand-written ' + m + ' (bench/yardsticks.py)':<58}{hand / 1e6:>10.2f} M steps/s   1x")
        print(
            f"{'bqlmj ' + m + ' through learner.run, same runs':<58}{ours / 1e6:>10.2f} M steps/s   "
            f"{ours / hand:.2f}x the yardstick"
        )
    for m in ("bq-q", "sarsa", "bq-sarsa", "sa-q", "bq-sa-q", "eql", "bq-esl", "adaptive-q"):
        r = bqlmj_rate(m, seconds / 2)
        print(f"{'bqlmj ' + m:<58}{r / 1e6:>10.2f} M steps/s   {q / r:.2f}x the time per step of q")
    print_mujoco(seconds)
    plain, recorded, episodes = recording_cost()
    print(
        f"recording (cliffwalk bq-q run 0, {episodes} episodes recorded): unrecorded {plain * 1e3:.1f} ms, "
        f"recorded {recorded * 1e3:.0f} ms"
    )
