"""Mountain car, Example 2 of Wang, Li & Lin (2013), Eq. (12).

    v_{t+1} = min(0.07, max(-0.07, v_t + 0.001 F_t - 0.0025 cos(3 x_t)))
    x_{t+1} = min(0.5, max(-1.2, x_t + v_{t+1}))                       Eq. (12)

with F in {-1, 0, 1}; the velocity is set to 0 when the car is at the left wall
x = -1.2, and the goal is x = 0.5. This is Sutton & Barto's mountain car and
Gymnasium's ``MountainCar-v0``, which differs only in clipping x at 0.6 instead of
0.5 (the step that reaches the goal), and has no other disagreement.

The velocity clip, the left wall and the goal are rules of the task, not physics:
``advance`` and ``finish`` apply them whichever physics computes the hill term.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Callable, NamedTuple

import gymnasium as gym
import numpy as np

from bqlmj._jit import hot
from bqlmj.physics import Joint
from bqlmj.settings import Setting
from bqlmj.tasks import (
    MAX_EPISODES,
    MEANINGS,
    TEST_MAX_STEPS,
    Defaults,
    TrainDefaults,
    MuJoCoMap,
    Physics,
    PhysicsEnv,
    Presentation,
    Protocol,
    TaskSpec,
    as_params,
    real_vector,
)
from bqlmj.variants import Variant, scale_attr, set_attr

if TYPE_CHECKING:  # the floors above that call the task's protocol (types only)
    from xml.etree.ElementTree import Element

    import rerun as rr

    from bqlmj.config import Config
    from bqlmj.learner import Learner, Phase
    from bqlmj.tasks import Task


@dataclass(frozen=True)
class MountainCarParams:
    """Constants of Eq. (12), in the paper's units (one step is one time unit)."""

    engine: float = 0.001  # velocity change per step per unit of F
    gravity: float = 0.0025  # hill term: -gravity * cos(3 x)
    hill_frequency: float = 3.0  # the 3 in cos(3 x)
    x_min: float = -1.2
    x_goal: float = 0.5  # also the right end of the track
    v_max: float = 0.07
    reward_goal: float = 200.0
    reward_step: float = -1.0

    def constants(self) -> "Constants":
        """What the compiled functions read, by name."""
        return Constants(*(float(getattr(self, f.name)) for f in fields(self)))


class Constants(NamedTuple):
    """``MountainCarParams`` as the compiled functions read them (``p.engine``)."""

    engine: float
    gravity: float
    hill_frequency: float
    x_min: float
    x_goal: float
    v_max: float
    reward_goal: float
    reward_step: float


N_ACTIONS = 3  # action i applies F = i - 1


@hot
def hill_acceleration(x: float, action: int, p: Constants) -> float:
    """Velocity change per step of Eq. (12) before the clip: 0.001 F - 0.0025 cos(3x)."""
    return p.engine * (action - 1) - p.gravity * math.cos(p.hill_frequency * x)


@hot
def clip_velocity(v: float, p: Constants) -> float:
    return min(p.v_max, max(-p.v_max, v))


@hot
def finish(state: np.ndarray, p: Constants) -> tuple[float, bool]:
    """Eq. (12)'s position clip, the left wall (v = 0 at x = -1.2) and the goal, in place.

    Returns (reward, terminated). Every physics backend ends its step here.
    """
    x = min(p.x_goal, max(p.x_min, state[0]))
    state[0] = x
    if x == p.x_min:
        state[1] = 0.0
    if x >= p.x_goal:
        return p.reward_goal, True
    return p.reward_step, False


@hot
def advance(state: np.ndarray, dv: float, p: Constants) -> tuple[float, bool]:
    """Eq. (12) given the velocity change ``dv``: clip v_{t+1}, then x_{t+1} = x_t + v_{t+1}."""
    state[1] = clip_velocity(state[1] + dv, p)
    state[0] += state[1]
    return finish(state, p)


@hot
def step(state: np.ndarray, action: int, p: Constants) -> tuple[float, bool]:
    """One step of Eq. (12) in place; returns (reward, terminated)."""
    return advance(state, hill_acceleration(state[0], action, p), p)


@hot
def reset(rng: np.random.Generator, state: np.ndarray) -> None:
    """A random start, in place: x ~ U(-1.2, 0.5), v ~ U(-0.07, 0.07) (CHOICE: the paper
    draws "random values" without a range; this is the whole state space)."""
    state[0] = -1.2 + 1.7 * rng.random()
    state[1] = 0.07 * (2.0 * rng.random() - 1.0)


@hot
def reset_valley(rng: np.random.Generator, state: np.ndarray) -> None:
    """The other reading of the random starts, in place: x ~ U(-0.6, -0.4), v = 0, near
    the valley's bottom at rest (Gymnasium's MountainCar-v0 start)."""
    state[0] = -0.6 + 0.2 * rng.random()
    state[1] = 0.0


STARTS: dict[str, Callable[[np.random.Generator, np.ndarray], None]] = {
    "full": reset,
    "valley": reset_valley,
}  # the protocol's readings of "random values"


def check_state(state: Any, params: MountainCarParams) -> np.ndarray:
    s = real_vector(state, 2, "mountain-car state (x, v)")
    if not (params.x_min <= s[0] < params.x_goal and -params.v_max <= s[1] <= params.v_max):
        raise ValueError(f"mountain-car state {s.tolist()} is outside x in [-1.2, 0.5), v in [-0.07, 0.07]")
    return s.copy()


class MountainCarEnv(PhysicsEnv):
    """Mountain car of Wang, Li & Lin (2013), Example 2.

    ## Description
    An underpowered car in a valley must rock back and forth to reach the hilltop at
    x = 0.5. Dynamics: Eq. (12), or MuJoCo's pendulum track ``models/mountain_car.xml``
    (``physics=``), followed by the paper's clip, wall and goal rules.

    ## Action Space
    ``Discrete(3)``: F = -1, 0, +1 (action - 1).

    ## Observation Space
    ``Box(2, float64)``: position x in [-1.2, 0.5], velocity v in [-0.07, 0.07].

    ## Rewards
    +200 on the step that reaches x = 0.5, -1 on every other step.

    ## Starting State
    x ~ U(-1.2, 0.5), v ~ U(-0.07, 0.07); or exactly ``options={"state": (x, v)}``.

    ## Episode End
    Terminated at x = 0.5; truncated after 2500 steps by the registered time limit.

    ## Arguments
    ``physics``: ``"equations"`` (default), ``"mujoco"`` or ``"mujoco-native"``;
    ``params``: a :class:`MountainCarParams`; ``render_mode``: ``"rgb_array"`` or ``"human"``,
    as the cart-pole's (``models/mountain_car.xml``, its front camera); ``variant``: a physics
    variant (``bqlmj.variants``), as the cart-pole's.
    """

    task: str = "mountaincar"
    n_actions: int = N_ACTIONS
    check_state = staticmethod(check_state)
    reset_state = staticmethod(reset)
    bounded: tuple[int, ...] = (0,)  # as MountainCar-v0: the position, at rest

    # CHOICE: a step is one time unit of Eq. (12), not a time in seconds; videos play 30 steps
    # a second (Gymnasium's MountainCar-v0 does too).
    params_type: type = MountainCarParams
    render_fps: float = 30.0

    def __init__(
        self,
        physics: str = "equations",
        params: MountainCarParams = MountainCarParams(),
        render_mode: str | None = None,
        variant: str = "",
        width: int = 640,
        height: int = 480,
        camera: int | str | None = None,
    ) -> None:
        params = as_params(params, MountainCarParams)
        super().__init__(
            physics,
            params,
            gym.spaces.Box(
                np.array([params.x_min, -params.v_max]), np.array([params.x_goal, params.v_max]), dtype=np.float64
            ),
            render_mode=render_mode,
            variant=variant,
            width=width,
            height=height,
            camera=camera,
        )

    def info(self, action: int) -> dict[str, Any]:
        """The engine's F in {-1, 0, 1}."""
        return {"force": action - 1}

    @staticmethod
    def infos(states: np.ndarray, actions: np.ndarray, terminated: np.ndarray, p: Constants) -> dict[str, np.ndarray]:
        """``info`` of many envs after a step."""
        return {"force": actions - 1}


# --- the MuJoCo mapping (models/mountain_car.xml): the track is a circle of radius R = 1/3 ------
# around a hinge, so hinge angle phi = k x + pi/2 with k = 3 (= 1/R) and x'' = phi'' / k; the
# model's timestep is one of the paper's steps.


@hot
def hinge_angle(x: float, k: float) -> float:
    """The mountain car's hinge angle from the bottom, phi = k x + pi/2 (k = 3 = 1/R)."""
    return k * x + 0.5 * math.pi


class Joints(NamedTuple):
    hinge: Joint  # the arm's angle from the bottom, phi = 3x + pi/2


class Actuators(NamedTuple):
    engine: np.ndarray  # F in {-1, 0, 1} (gear: the model's)


@hot
def mj_set(state: np.ndarray, action: int, p: Constants, j: Joints, u: Actuators) -> None:
    k = p.hill_frequency
    j.hinge.qpos[0], j.hinge.qvel[0], u.engine[0] = hinge_angle(state[0], k), k * state[1], action - 1.0


@hot
def mj_advance(state: np.ndarray, j: Joints, p: Constants) -> tuple[float, bool]:
    """Eq. (12) with MuJoCo's acceleration: timestep 1, so dv = x'' = phi'' / k."""
    return advance(state, j.hinge.qacc[0] / p.hill_frequency, p)


@hot
def mj_read(state: np.ndarray, j: Joints, p: Constants) -> tuple[float, bool]:
    """The state after ``mj_step`` (position already moved), then Eq. (12)'s clip and rules."""
    k = p.hill_frequency
    state[0] = (j.hinge.qpos[0] - 0.5 * math.pi) / k
    state[1] = clip_velocity(j.hinge.qvel[0] / k, p)
    return finish(state, p)


# --- the task: Example 2's protocol and everything the package asks of it --------------------


def starts(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The shared learning and test starts, drawn once from ``protocol_seed`` (read-only arrays)."""
    return _starts(cfg.protocol_seed, cfg.episodes, cfg.test_episodes, cfg.starts, cfg.test_starts)


@functools.lru_cache(maxsize=16)  # every run of a sweep shares them: drawn once per process
def _starts(
    seed: int, episodes: int, test_episodes: int, reading: str, test_reading: str
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = np.zeros((episodes + test_episodes, 2))
    draw = STARTS[reading]
    for row in out:
        draw(rng, row)
    test = out[episodes:]
    if test_reading == "rest":  # CHOICE: the other reading of the test starts, at rest
        test[:, 1] = 0.0
    out.flags.writeable = False
    return out[:episodes], test


def protocol(cfg: Config, learner: Learner) -> tuple[dict[str, float], Phase]:
    """300 learning and 40 test starts drawn once from ``protocol_seed`` and shared by every
    method and run; episodes cut at 2500 steps. Metrics: LE, cumulative, TLE (mean length
    of the test episodes that reach the goal: CHOICE, the paper's values are only
    consistent with excluding failures), success (share of test episodes reaching it)."""
    learn_starts, test_starts = starts(cfg)
    learn = learner.phase("learn", cfg.episodes, starts=learn_starts)
    test = learner.phase("test", cfg.test_episodes, starts=test_starts, learn=False, max_steps=cfg.test_max_steps)
    reached = test.steps[test.terminated]
    return {
        "LE": float(learn.steps.mean()),
        "cumulative": float(learn.returns.mean()),
        "TLE": float(reached.mean()) if reached.size else float("nan"),
        "success": float(test.terminated.mean()) if test.steps.size else float("nan"),
    }, learn


def compiled(
    physics: str = "equations", model_file: str = "", integrator: str = "explicit", variant: Variant | None = None
) -> Task:
    """The mountain car's compiled functions under ``physics`` (and its model file and variant)."""
    from bqlmj.discretize import N_GRID, grid11
    from bqlmj.tasks import physics_task

    return physics_task(SPEC, MountainCarParams(), physics, model_file, integrator, grid11, reset, N_GRID, variant)


# --- physics variants (bqlmj.variants): what Eq. (12) leaves out -------------------------------

HINGE, CAR = ".//joint[@name='hinge']", ".//body[@name='arm']/inertial"
RADIUS = 1.0 / 3.0  # the arm, models/mountain_car.xml


def rolling(root: Element, c: float) -> None:
    """Rolling resistance: the hinge's damping b = c m R^2, so that x'' gains -c x' (the
    velocity loses the share c per step); mj_step's Euler integrates it implicitly."""
    car = root.find(CAR)
    assert car is not None and "mass" in car.attrib, "models/mountain_car.xml: the arm has a mass"
    mass = float(car.attrib["mass"])
    set_attr(root, HINGE, "damping", c * mass * RADIUS**2)


def car_mass(root: Element, f: float) -> None:
    """A car f times heavier: gravity's pull along the track is unchanged, the engine's
    acceleration (a fixed torque) is 1/f of Eq. (12)'s."""
    scale_attr(root, CAR, "mass", f)


VARIANTS = (
    *(
        Variant(
            f"rolling-{c:g}",
            f"rolling resistance: x'' - {c:g} x' (joint damping)",
            ((rolling, c),),
            axis="rolling resistance",
            size=c,
        )
        for c in (0.001, 0.003)
    ),
    *(
        Variant(
            f"car-mass-{f:g}",
            f"car mass x {f:g} (the engine's acceleration / {f:g})",
            ((car_mass, f),),
            axis="car mass",
            size=round(f - 1.0, 12),
        )
        for f in (1.2, 1.5)
    ),
)


def draw_policy(rec: rr.RecordingStream, path: str, Q: np.ndarray) -> None:
    """The greedy action on the 11 x 11 grid: rows are velocity bins from -0.07 (top) to
    0.07, columns position bins from -1.2 to 0.5."""
    import rerun as rr

    rec.log(path, rr.Tensor(Q.argmax(axis=1).reshape(11, 11).T, dim_names=("v", "x")))


SETTINGS = (
    TEST_MAX_STEPS,
    Setting("test_episodes", 40, "test starts", within=f"0..{MAX_EPISODES}"),
    Setting("protocol_seed", 2013, "seed of the shared learning and test starts", within="0..9223372036854775807"),
    Setting(
        "test_starts",
        "drawn",
        "CHOICE: test from the drawn starts, or from rest (their x, v = 0)",
        choices=("drawn", "rest"),
    ),
    Setting(
        "starts",
        "full",
        "CHOICE: random starts over the full state space, or valley (x ~ U(-0.6, -0.4), v = 0)",
        choices=("full", "valley"),
    ),
)


SPEC = TaskSpec(
    name="mountaincar",
    title="mountain car (Example 2)",
    physics=Physics(
        dt=1.0,
        state_names=("x", "v"),
        n_states=121,
        n_actions=N_ACTIONS,
        compiled=compiled,
        choices=("equations", "mujoco", "mujoco-native"),
        steps={"explicit": step},
        params=MountainCarParams,
        mujoco=MuJoCoMap(
            model="mountain_car.xml",
            joints=Joints,
            actuators=Actuators,
            bodies=("arm",),
            timestep=1.0,
            set=mj_set,
            read=mj_read,
            advance={"explicit": mj_advance},
        ),
        variants={v.name: v for v in VARIANTS},
    ),
    protocol=Protocol(
        run=protocol,
        metrics=("LE", "cumulative", "TLE", "success", "time_s"),
        meanings={
            **MEANINGS,
            "TLE": "mean steps of the test episodes that reach the goal",
            "success": "share of the {test_episodes} test episodes reaching the goal",
        },
        settings=SETTINGS,
    ),
    presentation=Presentation(
        state_units=("", "per step"),
        action_values=(-1.0, 0.0, 1.0),
        action_label="engine force F",
        draw_policy=draw_policy,
    ),
    defaults=Defaults(
        paper=dict(
            gamma=0.99,
            alpha_b=0.05,
            gamma_b=0.99,
            alpha={"q": 0.5, "sarsa": 0.5, "adaptive-q": 0.5, "sa-q": 0.7, "eql": 0.5, "esl": 0.5},
        ),
        choices=dict(
            t0=1.0,
            t_decay=0.98,
            t_min=0.01,
            t_low=0.5,
            t_vlow=0.05,
            qtilde_high=10.0,
            dv_width=1.0,
            alpha_max=0.5,
            episodes=300,
            max_steps=2500,
            test_max_steps=2500,
            test_episodes=40,
        ),
        train=TrainDefaults(methods=None, runs=100, record_every=50, physics="mujoco"),
    ),
)
