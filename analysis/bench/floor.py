"""``--mujoco``: the MuJoCo floor of each task's model (the least MuJoCo work that gives mj_step's
states, by hand in ``yardsticks``), a bare mj_step loop, and bqlmj's MuJoCo physics."""

from __future__ import annotations

import time

import numpy as np

from analysis.bench import yardsticks
from analysis.bench.common import bqlmj_rate
from bqlmj.tasks.cartpole import FORCES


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
