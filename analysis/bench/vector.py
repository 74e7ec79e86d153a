"""``--vector``: the vector envs at N = 1024 against Gymnasium's own, SyncVectorEnv and a numpy
vectorization of Eq. (12); and what bounds the mountain car (libm's cos)."""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np

from bqlmj.tasks.cartpole import FORCES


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
