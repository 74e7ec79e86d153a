"""Speed of bqlmj's learning loop against baselines measured in the same process.

Cart-pole, 162 boxes, 5 forces, Boltzmann selection at the cart-pole's default
temperature (printed). Reports steps/s of:

1. a plain Python Q-learner over Gymnasium's CartPole-v1 (the baseline);
2. bqlmj's compiled Q-learning loop, and its ratio to (1) (target >= 100x);
2b. the yardsticks: hand-written single-purpose numba loops of Q-learning and of backward
   Sarsa on the cart-pole (``analysis/bench/yardsticks.py``: nothing imported from bqlmj, the
   state in locals, the constants as literals, no generality, no fault checks, no traces),
   and bqlmj's ``q`` and ``bq-sarsa`` through ``learner.run`` as a ratio to each (target
   >= 0.9x). Both take the same random streams and must give the same trial lengths, checked;
3. bqlmj's backward and enhanced methods, as a ratio to (2) (target: no more than 2x slower);
4. the MuJoCo floor on each task's model: a numba loop of only the calls a step needs (the
   stages of mj_forward and Euler by hand, ``analysis/bench/yardsticks.py``), a bare ``mj_step`` loop, and
   bqlmj's Q-learning on ``physics=mujoco`` and ``mujoco-native``, alternating, as ratios to the
   floor (target >= 0.8x);
5. a recorded run against the same run unrecorded (the recording's cost).

``--vector`` instead measures the vector envs (``gym.make_vec(...,
vectorization_mode="vector_entry_point")``) at N = 1024, random actions: the cart-pole
against Gymnasium's own ``CartPoleVectorEnv`` (numpy; target >= 2x) and a
``SyncVectorEnv`` of the single envs, the mountain car against a numpy vectorization of
Eq. (12) written here (target >= 2x).

``--mujoco`` measures (4) alone.

``--rows`` instead measures ``train``'s bookkeeping per run at 10^2, 10^3 and 10^4 tiny
runs, on the local executor and on Ray.

Run: ``python -m analysis.bench [--seconds S]``. Timings move 15-35% between runs on a
shared 2-core machine: compare ratios, not absolute figures.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from bqlmj.config import default_config
from bqlmj.results import atomic_write
from bqlmj import tasks
from bqlmj.learner import make_task, run, run_rng
from bqlmj.tasks.cartpole import FORCES

from analysis.bench import yardsticks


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


# model, variant, forces, the |qpos| past which the floor loops restart (the cart-pole's x limit; the
# mountain car's track is phi in [-2.03, 3.07]: unbounded, the arm winds up and libm's sin/cos of huge
# angles slow it 2x), and the floor: the stages and Euler by hand; the stages with the constraint
# rows and solve and MuJoCo's mj_Euler (friction loss); four passes of the stages and RK4 by hand.
FLOOR_MODELS = {
    "cartpole": ("cartpole.xml", "", FORCES, 2.4, "stages"),
    "mountaincar": ("mountain_car.xml", "", (-1.0, 0.0, 1.0), 3.2, "stages"),
    "cartpole friction": ("variants/cartpole-friction.xml", "friction", FORCES, 2.4, "calls"),
    "cartpole rk4": ("variants/cartpole-rk4.xml", "rk4", FORCES, 2.4, "rk4"),
}
FLOOR_NAMES = {
    "stages": "floor: the stages and Euler by hand (yardsticks.mujoco_floor)",
    "calls": "floor: stages, constraint, mj_Euler (yardsticks.mujoco_calls)",
    "rk4": "floor: 4 passes of the stages, RK4 by hand (mujoco_rk4_floor)",
}


def mujoco_floor_rates(model: str, seconds: float, rounds: int = 3) -> dict[str, list[float]]:
    """steps/s per round, alternating in this process: the floor of ``FLOOR_MODELS[model]`` (the
    least MuJoCo work that gives mj_step's states, random forces, on the model without the geoms it
    only draws; checked equal to mj_step's states on the full model bit for bit first), the same
    floor on the full model, a bare mj_step loop, and bqlmj's Q-learning on ``mujoco`` (the
    paper's models) and on ``mujoco-native``."""
    import mujoco

    from bqlmj.physics import model_path

    name, variant, forces, limit, kind = FLOOR_MODELS[model]
    task = model.split()[0]
    full = mujoco.MjModel.from_xml_path(str(model_path(name)))
    m = yardsticks.without_geoms(str(model_path(name)))  # the floor steps what the physics reads
    datas = [mujoco.MjData(m) for _ in range(2)]
    on_full = mujoco.MjData(full)
    yardsticks.mujoco_timer_off()
    stages = yardsticks.mujoco_addresses(yardsticks.FLOOR_STAGES)
    calls = yardsticks.mujoco_addresses(yardsticks.FRICTION_CALLS)
    step = int(yardsticks.mujoco_addresses(["mj_step"])[0])
    f = np.random.default_rng(0).choice(np.array(forces), 1024)
    h, scratch = m.opt.timestep, (np.zeros((4, 2 * m.nv)), np.zeros((4, m.nv)))

    def floor(d, n=100_000, m=m):
        a = m._address, d._address, d.ctrl, d.qpos, d.qvel
        if kind == "stages":
            yardsticks.mujoco_floor(stages, *a, d.qacc_smooth, h, f, n, limit)
        elif kind == "calls":
            yardsticks.mujoco_calls(calls, *a, f, n, limit)
        else:
            yardsticks.mujoco_rk4_floor(stages, *a, d.qacc_smooth, h, f, n, limit, *scratch)

    def bare(d, n=100_000):  # on the full model, as a user steps it
        yardsticks.bare_mj_step(step, full._address, d._address, d.ctrl, d.qpos, d.qvel, f, n, limit)

    reference, bare_data = mujoco.MjData(full), mujoco.MjData(full)
    floor(datas[0], 20_000), bare(reference, 20_000)
    same = all(np.array_equal(getattr(datas[0], k), getattr(reference, k)) for k in ("qpos", "qvel"))
    assert same, f"{model}: the floor's states differ from mj_step's after 20,000 steps"

    def timed(fn):
        fn(datas[0])  # compile, warm
        k, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / rounds:
            fn(datas[0])
            k += 1
        return k * 100_000 / (time.perf_counter() - t0)

    kw = {"variant": variant} if variant else {}
    ways = {
        FLOOR_NAMES[kind]: lambda: timed(floor),
        "the same floor on the full model (its geoms drawn only)": lambda: timed(lambda d: floor(on_full, m=full)),
        "bare mj_step loop (yardsticks.bare_mj_step)": lambda: timed(lambda d: bare(bare_data)),
        **({} if variant else {"bqlmj q, physics=mujoco": lambda: bqlmj_rate("q", seconds / rounds, "mujoco", task)}),
        "bqlmj q, physics=mujoco-native": lambda: bqlmj_rate("q", seconds / rounds, "mujoco-native", task, **kw),
    }
    rates = {k: [] for k in ways}
    for _ in range(rounds):
        for k, way in ways.items():
            rates[k].append(way())
    return rates


def print_mujoco(seconds: float, rounds: int = 3) -> None:
    for model in FLOOR_MODELS:
        rates = mujoco_floor_rates(model, seconds, rounds)
        floor = rates[next(iter(rates))]
        print(
            f"{model} ({FLOOR_MODELS[model][0]}), {rounds} rounds alternating: the best round's steps/s, x the best "
            "floor; in brackets each round's ratio to that round's floor"
        )
        for k, r in rates.items():
            ratios = ", ".join(f"{x / y:.2f}" for x, y in zip(r, floor))
            print(f"  {k:<64}{max(r) / 1e3:>7.0f} k   {max(r) / max(floor):.2f}x   ({ratios})")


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


class NumpyMountainCars:
    """N mountain cars of Eq. (12) in numpy, written here as a user of Gymnasium's vector API
    would (Gymnasium has no vector mountain car): x ~ U(-1.2, 0.5), v ~ U(-0.07, 0.07),
    reward -1 a step and 200 at the goal, next-step autoreset. The yardstick of the vector
    mountain car; shares no code with bqlmj."""

    def __init__(self, n: int, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.x, self.v = self.rng.uniform(-1.2, 0.5, n), self.rng.uniform(-0.07, 0.07, n)
        self.done = np.zeros(n, bool)

    def step(self, a):
        v = np.clip(self.v + 0.001 * (a - 1) - 0.0025 * np.cos(3.0 * self.x), -0.07, 0.07)
        x = np.clip(self.x + v, -1.2, 0.5)
        v[x == -1.2] = 0.0
        goal = x >= 0.5
        reward = np.where(goal, 200.0, -1.0)
        n = int(self.done.sum())
        if n:  # next-step autoreset
            x[self.done], v[self.done] = self.rng.uniform(-1.2, 0.5, n), self.rng.uniform(-0.07, 0.07, n)
            reward[self.done], goal[self.done] = 0.0, False
        self.x, self.v, self.done = x, v, goal
        return np.stack([x, v], 1), reward, goal, np.zeros_like(goal), {}


def _rate(env, n_actions, n, seconds):
    rng = np.random.default_rng(0)
    actions = [rng.integers(0, n_actions, n) for _ in range(64)]
    env.step(actions[0])  # compile
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(actions[steps // n % 64])
        steps += n
    return steps / (time.perf_counter() - t0)


class BatchFloor:
    """N cart-poles of models/cartpole.xml in ``mujoco.batch.Batch`` (MuJoCo's own batch, one
    thread): each step sets every simulation's force and calls mj_step once, no reset, no
    reward, no termination: less than a vector env does, the floor of its MuJoCo work."""

    def __init__(self, n: int):
        import mujoco
        import mujoco.batch

        from bqlmj.physics import model_path

        self.batch = mujoco.batch.Batch(mujoco.MjModel.from_xml_path(str(model_path("cartpole.xml"))), n, nthread=1)
        self.ctrl = self.batch.bind("ctrl")
        self.forces = np.array(FORCES)
        self.num_envs = n

    def reset(self, seed=None):
        self.batch.reset()
        return None, {}

    def step(self, actions):
        self.ctrl[:, 0] = self.forces[actions]
        self.batch.step()
        return None, None, None, None, {}


def vector_rates(n: int = 1024, seconds: float = 3.0) -> dict[str, float]:
    """Env steps/s at N = n, random actions, in this process: bqlmj's vector cart-pole and
    mountain car, Gymnasium's own CartPoleVectorEnv (numpy), SyncVectorEnv over n of bqlmj's
    single cart-poles, and ``NumpyMountainCars``."""
    import bqlmj  # noqa: F401 -- the ids

    def make(env_id, **kw):
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
        env.reset(seed=0)
        return env

    sync = gym.vector.SyncVectorEnv([lambda: gym.make("bqlmj/CartPole-v0") for _ in range(n)])
    sync.reset(seed=0)
    sync_mj = gym.vector.SyncVectorEnv(
        [lambda: gym.make("bqlmj/CartPole-v0", physics="mujoco-native") for _ in range(n)]
    )
    sync_mj.reset(seed=0)
    envs = {
        "gymnasium CartPoleVectorEnv": (make("CartPole-v1"), 2),
        "bqlmj vector cart-pole": (make("bqlmj/CartPole-v0"), 5),
        "bqlmj vector cart-pole, info=False": (make("bqlmj/CartPole-v0", info=False), 5),
        "SyncVectorEnv of bqlmj cart-poles": (sync, 5),
        "numpy mountain cars (bench)": (NumpyMountainCars(n), 3),
        "bqlmj vector mountain car": (make("bqlmj/MountainCar-v0"), 3),
        "bqlmj vector mountain car, info=False": (make("bqlmj/MountainCar-v0", info=False), 3),
        "bqlmj vector cart-pole, mujoco-native": (make("bqlmj/CartPole-v0", physics="mujoco-native"), 5),
        "SyncVectorEnv of mujoco-native cart-poles": (sync_mj, 5),
        "mujoco.batch mj_step, 1 thread (floor)": (BatchFloor(n), 5),
    }
    rates = dict.fromkeys(envs, 0.0)
    for _ in range(3):  # alternate, keep each one's best
        for name, (env, k) in envs.items():
            rates[name] = max(rates[name], _rate(env, k, n, seconds / 3))
    return rates


def cos_costs(n: int = 1024, seconds: float = 1.0) -> dict[str, float]:
    """Nanoseconds per ``cos(3 x)``, x ~ U(-0.7, 0.5) (where the vector mountain cars are),
    over n arguments at a time: compiled (libm) on the same n each call, on 64 fresh sets
    in turn, and on fresh sets sorted; numpy's ``np.cos`` on fresh sets. What bounds the
    vector mountain car: libm's cos branches on its argument's range, and the branches
    mispredict when the arguments change."""
    from numba import njit

    @njit
    def cos3(x, out):
        for i in range(x.shape[0]):
            out[i] = math.cos(3.0 * x[i])

    rng = np.random.default_rng(0)
    fresh = [rng.uniform(-0.7, 0.5, n) for _ in range(64)]
    ordered = [np.sort(x) for x in fresh]
    out = np.empty(n)
    ways = {
        "compiled, the same arguments": lambda k: cos3(fresh[0], out),
        "compiled, fresh arguments": lambda k: cos3(fresh[k % 64], out),
        "compiled, fresh arguments sorted": lambda k: cos3(ordered[k % 64], out),
        "numpy np.cos, fresh arguments": lambda k: np.cos(3.0 * fresh[k % 64], out=out),
    }
    best = dict.fromkeys(ways, math.inf)
    for _ in range(3):
        for name, f in ways.items():
            f(0)
            k, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds / 3:
                f(k)
                k += 1
            best[name] = min(best[name], (time.perf_counter() - t0) / (k * n) * 1e9)
    return best


def print_vector(seconds):
    r = vector_rates(seconds=seconds)
    print("N = 1024 envs, random actions, env steps/s (best of 3 alternating)")
    for name, rate in r.items():
        print(f"  {name:<40}{rate / 1e6:>8.2f} M")
    cp, mc = r["bqlmj vector cart-pole, info=False"], r["bqlmj vector mountain car, info=False"]
    gym_cp = r["gymnasium CartPoleVectorEnv"]
    print(  # like for like: Gymnasium's CartPoleVectorEnv and the numpy mountain cars give info {}
        f"  cart-pole, info=False: {cp / gym_cp:.2f}x Gymnasium's CartPoleVectorEnv (whose info is {{}}; "
        f"target >= 2x); with SyncVectorEnv's info (the default) {r['bqlmj vector cart-pole'] / gym_cp:.2f}x; "
        f"{r['bqlmj vector cart-pole'] / r['SyncVectorEnv of bqlmj cart-poles']:.0f}x SyncVectorEnv"
    )
    print(
        f"  mountain car, info=False: {mc / r['numpy mountain cars (bench)']:.2f}x the numpy vectorization "
        f"(target >= 2x); with its info {r['bqlmj vector mountain car'] / r['numpy mountain cars (bench)']:.2f}x"
    )
    mj = r["bqlmj vector cart-pole, mujoco-native"]
    print(
        f"  mujoco-native cart-pole: {mj / r['mujoco.batch mj_step, 1 thread (floor)']:.2f}x mujoco.batch's bare "
        f"mj_step, {mj / r['SyncVectorEnv of mujoco-native cart-poles']:.0f}x SyncVectorEnv, "
        f"{r['bqlmj vector cart-pole'] / mj:.0f}x slower than the equations' vector env"
    )
    print("cos(3 x) over 1024 arguments at a time, ns each (best of 3 alternating):")
    for name, ns in cos_costs().items():
        print(f"  {name:<40}{ns:>8.1f} ns")


def row_overhead(sizes=(100, 1000, 10_000), executor="local", workers=2) -> list[tuple[int, float]]:
    """Wall time of ``train`` for N tiny cliff-walk runs (~0.05 ms of work each), in this
    process: what the bookkeeping costs per run as N grows (it must not grow)."""
    import tempfile
    from contextlib import redirect_stderr, redirect_stdout
    from io import StringIO
    from pathlib import Path

    from bqlmj.train import main as train

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            t0 = time.perf_counter()
            with redirect_stdout(StringIO()), redirect_stderr(StringIO()):
                code = train(
                    [
                        "cliffwalk",
                        "--method",
                        "q",
                        "--runs",
                        str(n),
                        "--episodes",
                        "1",
                        "--max-steps",
                        "2",
                        "--test-max-steps",
                        "1",
                        "--no-record",
                        "--workers",
                        str(workers),
                        "--executor",
                        executor,
                        "--out",
                        str(Path(tmp) / f"{executor}{n}"),
                    ]
                )
            assert code == 0, f"train failed on {n} runs"
            out.append((n, time.perf_counter() - t0))
    return out


def print_row_overhead(executor):
    rows = row_overhead(executor=executor)
    print(f"{executor} executor, 2 workers: wall time of train for N tiny cliff-walk runs")
    for i, (n, wall) in enumerate(rows):
        marginal = (
            ""
            if i == 0
            else (
                f"   {(wall - rows[i - 1][1]) / (n - rows[i - 1][0]) * 1e3:.3f} ms per added run "
                f"({rows[i - 1][0]} -> {n})"
            )
        )
        print(f"  N = {n:>6}: {wall:7.2f} s{marginal}")


def live_cost(runs: int = 400, rounds: int = 3, workers: int = 1) -> dict[str, list[float]]:
    """Wall time of ``train mountaincar --method q`` (equations, ``workers``) for ``runs`` runs,
    with --no-record (the baseline) and with --record-runs 0 (the recording open from the start:
    every run's learning curve logged as its row arrives, the streaming that a viewer sees,
    no run re-recorded), alternating, each in a fresh process and folder."""
    import subprocess
    import sys
    import tempfile

    base = ["mountaincar", "--method", "q", "--runs", str(runs), "--physics", "equations", "--workers", str(workers)]
    ways = {"--no-record": ["--no-record"], "curves streamed (--record-runs 0)": ["--record-runs", "0"]}
    out: dict[str, list[float]] = {k: [] for k in ways}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            for name, extra in ways.items():
                t0 = time.perf_counter()
                cmd = [sys.executable, "-m", "bqlmj.train", *base, *extra, "--out", f"{tmp}/{r}{len(extra)}"]
                subprocess.run(cmd, check=True, capture_output=True)
                out[name].append(time.perf_counter() - t0)
    return out


def print_live_cost():
    runs = 400
    for workers in (1, 2):
        t = live_cost(runs, workers=workers)
        print(f"train mountaincar --method q, {runs} runs, equations, {workers} worker(s): wall s (fresh processes)")
        for name, walls in t.items():
            print(f"  {name:<36}" + "  ".join(f"{w:6.2f}" for w in walls) + f"   median {np.median(walls):.2f}")
        a, b = (np.median(w) for w in t.values())
        print(f"  streaming the curves: {(b - a) / runs * 1e3:+.2f} ms a run ({b / a:.3f}x the wall time)")


SPEED_DOC = Path(__file__).resolve().parents[2] / "docs" / "speed.md"


def markers(mode: str) -> tuple[str, str]:
    """The comments around a mode's generated block in docs/speed.md."""
    return f"<!-- bench:{mode}:start -->", f"<!-- bench:{mode}:end -->"


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self):
        for s in self.streams:
            s.flush()


def block(mode: str, argv: list[str], output: str, loads: tuple[float, float], when: str) -> str:
    """A mode's block of docs/speed.md: the command, its date, the machine's CPUs and load, the
    versions, and the bench's report as it printed it."""
    from importlib.metadata import version

    start, end = markers(mode)
    versions = ", ".join(f"{n} {version(n)}" for n in ("numpy", "numba", "mujoco", "gymnasium"))
    return (
        f"{start}\n"
        f"Written by `python -m analysis.bench {' '.join(argv)}`, {when}, on {os.cpu_count()} CPUs (load "
        f"average {loads[0]:.2f} at the start, {loads[1]:.2f} at the end); Python {platform.python_version()}, "
        f"{versions}. Generated: run it again rather than edit it.\n\n"
        f"```text\n{output.rstrip()}\n```\n{end}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="time per measurement")
    ap.add_argument(
        "--write",
        nargs="?",
        type=Path,
        const=SPEED_DOC,
        metavar="PAGE",
        help="also write the report into PAGE (default: docs/speed.md) between its bench:MODE markers",
    )
    ap.add_argument(
        "--vector", action="store_true", help="instead: the vector cart-pole against SyncVectorEnv at N = 1024"
    )
    ap.add_argument("--mujoco", action="store_true", help="instead: the MuJoCo floor against bqlmj's MuJoCo physics")
    ap.add_argument(
        "--rows",
        action="store_true",
        help="instead: the per-run bookkeeping cost of train at 10^2, 10^3, 10^4 runs (local and Ray)",
    )
    ap.add_argument("--live", action="store_true", help="instead: what streaming the learning curves costs train")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        ap.error(f"--seconds must be a positive number, got {args.seconds}")
    asked = [m for m in ("live", "vector", "mujoco", "rows") if getattr(args, m)]
    if len(asked) > 1:  # one mode a run: two would silently run one of them
        print(
            f"analysis.bench: error: --{asked[0]} and --{asked[1]} are two modes: run them one at a time",
            file=sys.stderr,
        )
        return 2
    mode = asked[0] if asked else "loops"
    if args.write is None:
        measure(args)
        return 0
    start, end = markers(mode)
    try:
        text = args.write.read_text()
    except OSError as e:
        print(f"analysis.bench: error: --write {args.write}: {e.strerror or e}", file=sys.stderr)
        return 2
    if text.count(start) != 1 or text.count(end) != 1 or text.index(start) > text.index(end):
        print(f"analysis.bench: error: --write {args.write} has no one {start} ... {end} block", file=sys.stderr)
        return 2
    when, load0 = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    buf = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, buf)):
        measure(args)
    new = block(mode, argv, buf.getvalue(), (load0, os.getloadavg()[0]), when)
    old = text[text.index(start) : text.index(end) + len(end)]
    try:
        atomic_write(args.write, text.replace(old, new))  # the page as it was, or with the new block: never half
    except OSError as e:
        print(f"analysis.bench: error: cannot write {args.write}: {e.strerror or e}", file=sys.stderr)
        return 1
    print(f"analysis.bench: wrote the {mode} block of {args.write}", file=sys.stderr)
    return 0


def measure(args) -> None:
    if args.live:
        print_live_cost()
        return
    if args.vector:
        print_vector(args.seconds)
        return
    if args.mujoco:
        print_mujoco(args.seconds)
        return
    if args.rows:
        print_row_overhead("local")
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray executor: not installed (pip install 'bqlmj[ray]')")
        else:
            print_row_overhead("ray")
        return
    T = default_config("cartpole", "q").t0
    print(f"cart-pole, 162 boxes, 5 forces, Boltzmann T = {T:g} (constant), one core")
    base = python_baseline(args.seconds, T)
    print(f"{'plain Python Q-learner over Gymnasium CartPole-v1':<58}{base / 1e3:>10.1f} k steps/s   1x")
    q = bqlmj_rate("q", args.seconds)
    print(f"{'bqlmj q (numba, equations)':<58}{q / 1e6:>10.2f} M steps/s   {q / base:.0f}x baseline")
    for m in ("q", "bq-sarsa"):
        hand, ours = yardstick(m, args.seconds)
        print(f"{'yardstick: hand-written ' + m + ' (bench/yardsticks.py)':<58}{hand / 1e6:>10.2f} M steps/s   1x")
        print(
            f"{'bqlmj ' + m + ' through learner.run, same runs':<58}{ours / 1e6:>10.2f} M steps/s   "
            f"{ours / hand:.2f}x the yardstick"
        )
    for m in ("bq-q", "sarsa", "bq-sarsa", "sa-q", "bq-sa-q", "eql", "bq-esl", "adaptive-q"):
        r = bqlmj_rate(m, args.seconds / 2)
        print(f"{'bqlmj ' + m:<58}{r / 1e6:>10.2f} M steps/s   {q / r:.2f}x the time per step of q")
    print_mujoco(args.seconds)
    plain, recorded, episodes = recording_cost()
    print(
        f"recording (cliffwalk bq-q run 0, {episodes} episodes recorded): unrecorded {plain * 1e3:.1f} ms, "
        f"recorded {recorded * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    sys.exit(main())
