"""Cart-pole balancing, Example 3 of Wang, Li & Lin (2013), Eqs. (13)-(16).

The paper takes the model of Juang (2005): explicit Euler at 0.02 s of

    theta_acc = (m g sin(theta) - cos(theta) [F + m_p l theta_dot^2 sin(theta)])
                / ((4/3) m l - m_p l cos^2(theta))                        Eq. (14)
    x_acc     = (F + m_p l [theta_dot^2 sin(theta) - theta_acc cos(theta)]) / m   Eq. (16)

with m = m_c + m_p the total mass and l the distance from the pivot to the pole's
centre of mass. Positions move with the old velocities (Eqs. 13 and 15). Without
friction these are the equations of Barto, Sutton & Anderson (1983), Sutton's
``pole.c`` and Gymnasium's ``CartPole-v1`` (``kinematics_integrator="euler"``).

The paper states the angle "in degree"; sin/cos take it in radians here (the
thresholds 12 deg, 6 deg, ... are converted once). The state is (x, x_dot, theta,
theta_dot) in m, m/s, rad, rad/s -- Gymnasium's order, not the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import gymnasium as gym
import numpy as np

from bqlmj._jit import hot
from bqlmj.physics import Joint, engine
from bqlmj.settings import Setting
from bqlmj.tasks import (
    MEANINGS,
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

FORCES = (-10.0, -5.0, 0.0, 5.0, 10.0)  # N, action i applies FORCES[i] to the cart


@dataclass(frozen=True)
class CartPoleParams:
    """Physical constants of Example 3; derived quantities are properties."""

    gravity: float = 9.8  # m/s^2
    mass_cart: float = 1.0  # kg
    mass_pole: float = 0.1  # kg (the paper's m_p)
    half_length: float = 0.5  # m, pivot to the pole's centre of mass (the paper's l)
    dt: float = 0.02  # s, the paper's sampling interval Delta
    x_limit: float = 2.4  # m, failure when |x| > x_limit
    theta_limit_deg: float = 12.0  # deg, failure when |theta| > theta_limit_deg
    reward_failure: float = -10.0
    reward_step: float = 0.0

    @property
    def total_mass(self) -> float:  # kg, the paper's m
        return self.mass_cart + self.mass_pole

    @property
    def theta_limit(self) -> float:  # rad
        return math.radians(self.theta_limit_deg)

    def constants(self, angle_unit: str = "rad") -> "Constants":
        """What the compiled functions read, by name; with ``angle_unit="deg"`` the failure
        bound is in degrees (the "degrees" reading)."""
        return Constants(
            float(self.gravity),
            float(self.mass_cart),
            float(self.mass_pole),
            float(self.half_length),
            float(self.dt),
            float(self.x_limit),
            float(self.theta_limit if angle_unit == "rad" else self.theta_limit_deg),
            float(self.reward_failure),
            float(self.reward_step),
            tuple(float(f) for f in FORCES),
        )


class Constants(NamedTuple):
    """``CartPoleParams`` as the compiled functions read them (``p.gravity``): SI units, the
    angle in the state's unit."""

    gravity: float
    mass_cart: float
    mass_pole: float
    half_length: float
    dt: float
    x_limit: float
    theta_limit: float  # rad (degrees in the "degrees" reading)
    reward_failure: float
    reward_step: float
    forces: tuple[float, ...]  # N, per action


N_ACTIONS = len(FORCES)


@hot
def accelerations(theta: float, theta_dot: float, force: float, p: Constants) -> tuple[float, float]:
    """(x_acc, theta_acc) in m/s^2 and rad/s^2 from Eqs. (16) and (14)."""
    g, m_p, l = p.gravity, p.mass_pole, p.half_length  # noqa: E741 (the paper's l)
    m = p.mass_cart + m_p
    sin, cos = math.sin(theta), math.cos(theta)
    theta_acc = (m * g * sin - cos * (force + m_p * l * theta_dot * theta_dot * sin)) / (
        (4.0 / 3.0) * m * l - m_p * l * cos * cos
    )
    x_acc = (force + m_p * l * (theta_dot * theta_dot * sin - theta_acc * cos)) / m
    return x_acc, theta_acc


@hot
def explicit_euler(state: np.ndarray, x_acc: float, theta_acc: float, dt: float) -> None:
    """Eqs. (13) and (15): positions advance with the old velocities, in place."""
    state[0] += dt * state[1]
    state[1] += dt * x_acc
    state[2] += dt * state[3]
    state[3] += dt * theta_acc


@hot
def semi_implicit_euler(state: np.ndarray, x_acc: float, theta_acc: float, dt: float) -> None:
    """MuJoCo's ``Euler`` order (a reading of Eqs. 13-16, not what they write): velocities
    first, then positions with the new velocities, in place."""
    state[1] += dt * x_acc
    state[0] += dt * state[1]
    state[3] += dt * theta_acc
    state[2] += dt * state[3]


INTEGRATORS = ("explicit", "semi-implicit")  # explicit: Eqs. (13), (15) as written


@hot
def failure_code(state: np.ndarray, p: Constants) -> int:
    """0 while balancing; bit 1 set when |x| > 2.4 m, bit 2 when |theta| > 12 deg."""
    code = 0
    if state[0] < -p.x_limit or state[0] > p.x_limit:
        code |= 1
    if state[2] < -p.theta_limit or state[2] > p.theta_limit:
        code |= 2
    return code


@hot
def reward_of(code: int, p: Constants) -> tuple[float, bool]:
    """(reward, terminated) after a step whose failure code is ``code``."""
    if code != 0:
        return p.reward_failure, True
    return p.reward_step, False


@hot
def advance_explicit(state: np.ndarray, x_acc: float, theta_acc: float, p: Constants) -> tuple[float, bool]:
    """Eqs. (13), (15) from the accelerations, then the failure bounds: (reward, terminated)."""
    explicit_euler(state, x_acc, theta_acc, p.dt)
    return reward_of(failure_code(state, p), p)


@hot
def advance_semi_implicit(state: np.ndarray, x_acc: float, theta_acc: float, p: Constants) -> tuple[float, bool]:
    """``semi_implicit_euler`` from the accelerations, then the failure bounds."""
    semi_implicit_euler(state, x_acc, theta_acc, p.dt)
    return reward_of(failure_code(state, p), p)


@hot
def step(state: np.ndarray, action: int, p: Constants) -> tuple[float, bool]:
    """One step of Eqs. (13)-(16) in place; returns (reward, terminated)."""
    x_acc, theta_acc = accelerations(state[2], state[3], p.forces[action], p)
    return advance_explicit(state, x_acc, theta_acc, p)


@hot
def step_semi_implicit(state: np.ndarray, action: int, p: Constants) -> tuple[float, bool]:
    """One step of Eqs. (14), (16) integrated semi-implicitly (``semi_implicit_euler``)."""
    x_acc, theta_acc = accelerations(state[2], state[3], p.forces[action], p)
    return advance_semi_implicit(state, x_acc, theta_acc, p)


@hot
def reset(rng: np.random.Generator, state: np.ndarray) -> None:
    """A trial's start, in place: x ~ U(-0.5, 0.5) m, theta ~ U(-4, 4) deg, velocities 0."""
    state[0] = -0.5 + rng.random()
    state[1] = 0.0
    state[2] = math.radians(4.0) * (2.0 * rng.random() - 1.0)
    state[3] = 0.0


# The "degrees" reading of the paper (analysis/cartpole_gap.py): the state holds theta
# and theta_dot in degrees and deg/s, as the paper writes; only sin/cos convert, so
# Eq. (14)'s theta_dot^2 terms and its result are taken in degrees as they stand.
@hot
def step_degrees(state: np.ndarray, action: int, p: Constants) -> tuple[float, bool]:
    """Eqs. (13)-(16) with the angle in degrees except inside sin/cos; p from constants("deg")."""
    x_acc, theta_acc = accelerations(math.radians(state[2]), state[3], p.forces[action], p)
    return advance_explicit(state, x_acc, theta_acc, p)


@hot
def reset_degrees(rng: np.random.Generator, state: np.ndarray) -> None:
    """``reset`` with theta in degrees."""
    reset(rng, state)
    state[2] = math.degrees(state[2])


def degrees_to_si(states: np.ndarray) -> np.ndarray:
    """Trace states of the "degrees" reading in SI units."""
    out = np.array(states, dtype=np.float64)
    out[:, 2:4] = np.radians(out[:, 2:4])
    return out


# --- the MuJoCo mapping (models/cartpole.xml): slider = x, hinge = theta, one force actuator -----


class Joints(NamedTuple):
    slider: Joint  # the cart on the track: x, x_dot
    hinge: Joint  # the pole on the cart: theta, theta_dot


class Actuators(NamedTuple):
    force: np.ndarray  # on the cart, N (gear 1)


@hot
def mj_set(state: np.ndarray, action: int, p: Constants, j: Joints, u: Actuators) -> None:
    """Write (x, x_dot, theta, theta_dot) into the slider and the hinge, the action's force
    into the actuator."""
    j.slider.qpos[0], j.slider.qvel[0], u.force[0] = state[0], state[1], p.forces[action]
    j.hinge.qpos[0], j.hinge.qvel[0] = state[2], state[3]


@hot
def mj_advance_explicit(state: np.ndarray, j: Joints, p: Constants) -> tuple[float, bool]:
    return advance_explicit(state, j.slider.qacc[0], j.hinge.qacc[0], p)


@hot
def mj_advance_semi_implicit(state: np.ndarray, j: Joints, p: Constants) -> tuple[float, bool]:
    return advance_semi_implicit(state, j.slider.qacc[0], j.hinge.qacc[0], p)


@hot
def mj_read(state: np.ndarray, j: Joints, p: Constants) -> tuple[float, bool]:
    """The state after ``mj_step``, then the failure bounds."""
    state[0], state[1] = j.slider.qpos[0], j.slider.qvel[0]
    state[2], state[3] = j.hinge.qpos[0], j.hinge.qvel[0]
    return reward_of(failure_code(state, p), p)


FAILURES = np.array([None, "x", "theta", "x,theta"], dtype=object)  # failure code -> the bounds crossed
FORCE_VALUES = np.array(FORCES)


@hot
def failure_codes(states: np.ndarray, p: Constants, out: np.ndarray) -> None:
    """``failure_code`` of every row of ``states``, into ``out``."""
    for i in range(states.shape[0]):
        out[i] = failure_code(states[i], p)


def check_state(state: Any, params: CartPoleParams) -> np.ndarray:
    s = real_vector(state, 4, "cart-pole state (x, x_dot, theta, theta_dot)")
    if failure_code(s, params.constants()):
        raise ValueError(
            f"cart-pole state {s.tolist()} is outside the failure bounds (|x| <= 2.4 m, |theta| <= 12 deg)"
        )
    return s.copy()


class CartPoleEnv(PhysicsEnv):
    """Cart-pole of Wang, Li & Lin (2013), Example 3.

    ## Description
    A pole hinged to a cart that moves on a frictionless track; the agent pushes the
    cart to keep the pole upright. Dynamics: Eqs. (13)-(16) (see the module docstring),
    or MuJoCo's from ``models/cartpole.xml`` (``physics=``).

    ## Action Space
    ``Discrete(5)``: the force (-10, -5, 0, 5, 10) N on the cart, in that order.

    ## Observation Space
    ``Box(4, float64)``: (x [m], x_dot [m/s], theta [rad], theta_dot [rad/s]); theta is
    measured from upright, positive clockwise as in pole.c.

    ## Rewards
    -10 on the step that fails, 0 on every other step.

    ## Starting State
    x ~ U(-0.5, 0.5) m, theta ~ U(-4, 4) deg, both velocities 0; or exactly
    ``options={"state": (x, x_dot, theta, theta_dot)}``.

    ## Episode End
    Terminated when |theta| > 12 deg or |x| > 2.4 m (``info["failure"]`` names the
    bound). Truncated after 120,000 steps by the registered time limit: a trial that
    gets there balanced the pole.

    ## Arguments
    ``physics``: ``"equations"`` (default), ``"mujoco"`` or ``"mujoco-native"``;
    ``params``: a :class:`CartPoleParams`; ``integrator``: ``"explicit"`` (Eqs. 13, 15 as
    written; the default) or ``"semi-implicit"`` (velocities first, as MuJoCo's Euler and
    the ``paper-calibrated`` preset; always so for ``mujoco-native``); ``render_mode``:
    ``"rgb_array"`` (``models/cartpole.xml`` drawn by MuJoCo's renderer from its side camera;
    headless with ``MUJOCO_GL=egl`` or ``osmesa``) or ``"human"`` (MuJoCo's viewer, where a
    display exists); ``variant``: a physics variant (``bqlmj.variants``; MuJoCo physics), whose
    noise and randomized parameters are drawn from the env's seed at the first and every
    seeded reset, and whose observation noise is in the observations returned.
    """

    task: str = "cartpole"
    n_actions: int = N_ACTIONS
    check_state = staticmethod(check_state)
    reset_state = staticmethod(reset)
    bounded: tuple[int, ...] = (0, 1, 2, 3)  # as CartPole-v1: every entry

    params_type: type = CartPoleParams
    render_fps: float = 50.0  # one frame a step of 0.02 s

    def __init__(
        self,
        physics: str = "equations",
        params: CartPoleParams = CartPoleParams(),
        integrator: str | None = None,
        render_mode: str | None = None,
        variant: str = "",
        width: int = 640,
        height: int = 480,
        camera: int | str | None = None,
    ) -> None:
        params = as_params(params, CartPoleParams)
        forced = engine(physics).integrator(INTEGRATORS)
        integrator = integrator or forced or "explicit"
        if integrator not in INTEGRATORS or forced not in (None, integrator):
            raise ValueError(
                f"integrator must be one of {', '.join(INTEGRATORS)} (mujoco-native: semi-implicit), got {integrator!r}"
            )
        # As Gymnasium's CartPole: twice the failure bounds, velocities unbounded (inf, so that sample()
        # and DtypeObservation(float32) work; finfo(float64).max overflowed both)
        high = np.array([2 * params.x_limit, np.inf, 2 * params.theta_limit, np.inf])
        super().__init__(
            physics,
            params,
            gym.spaces.Box(-high, high, dtype=np.float64),
            integrator,
            render_mode,
            variant,
            width,
            height,
            camera,
        )

    def info(self, action: int) -> dict[str, Any]:
        """Whether the step failed, the bounds it crossed (None, "x", "theta" or "x,theta") and
        the force applied, N."""
        code = failure_code(self.state, self.backend.params)
        return {"failed": code != 0, "failure": FAILURES[code], "force": FORCES[action]}

    @staticmethod
    def infos(states: np.ndarray, actions: np.ndarray, terminated: np.ndarray, p: Constants) -> dict[str, np.ndarray]:
        """``info`` of many envs after a step: a step fails exactly when it terminates."""
        failure = np.full(states.shape[0], None, dtype=object)
        failed = np.flatnonzero(terminated)
        if failed.size:
            codes = np.empty(failed.size, np.int64)
            failure_codes(states[failed], p, codes)
            failure[failed] = FAILURES[codes]
        return {"failed": terminated.copy(), "failure": failure, "force": FORCE_VALUES[actions]}


# --- the task: Example 3's protocol and everything the package asks of it --------------------


def protocol(cfg: Config, learner: Learner) -> tuple[dict[str, int], Phase]:
    """Up to ``episodes`` (5000) trials from random starts; the run succeeds on the first
    trial that balances ``max_steps`` (120,000). Metrics: trials (up to and including the
    successful one; 5000 for a failed run), failed, steps (all steps of the run)."""
    from bqlmj.kernel import UNTIL_SURVIVAL

    trials = learner.phase("learn", cfg.episodes, rule=UNTIL_SURVIVAL)
    failed = bool(trials.terminated[-1])
    return {"trials": int(trials.steps.size), "failed": int(failed), "steps": int(trials.steps.sum())}, trials


def compiled(
    physics: str = "equations",
    model_file: str = "",
    integrator: str = "explicit",
    variant: Variant | None = None,
    angle_unit: str = "rad",
) -> Task:
    """The cart-pole's compiled functions under ``physics``, read with ``integrator`` and
    ``angle_unit`` (degrees: Eqs. 13-16 as printed, equations only)."""
    from bqlmj.discretize import N_BOXES, box162, box162_degrees
    from bqlmj.tasks import Task, physics_task

    if angle_unit == "deg":
        return Task(
            "cartpole",
            step_degrees,
            CartPoleParams().constants("deg"),
            box162_degrees,
            reset_degrees,
            N_BOXES,
            N_ACTIONS,
            4,
            to_si=degrees_to_si,
        )
    return physics_task(SPEC, CartPoleParams(), physics, model_file, integrator, box162, reset, N_BOXES, variant)


# --- physics variants (bqlmj.variants): what Eqs. (13)-(16) leave out ------------------------

POLE, CART = ".//body[@name='pole']/inertial", ".//body[@name='cart']/inertial"
BARTO_FRICTION = (0.0005, 0.000002)  # mu_c (N) and mu_p (N m s) of Barto, Sutton & Anderson (1983)


def pole_mass(root: Element, f: float) -> None:
    """m_p x f: the pole's mass and its inertia about its centre (m_p l^2 / 3)."""
    scale_attr(root, POLE, "mass", f)
    scale_attr(root, POLE, "diaginertia", (f, f, 1.0))


def pole_length(root: Element, f: float) -> None:
    """l x f: the centre of mass moves out f times, the inertia about it (m_p l^2 / 3) grows
    f^2 times; the drawn pole too."""
    scale_attr(root, POLE, "pos", (1.0, 1.0, f))
    scale_attr(root, POLE, "diaginertia", (f * f, f * f, 1.0))
    scale_attr(root, ".//geom[@name='pole']", "fromto", (1.0, 1.0, 1.0, 1.0, 1.0, f))


def cart_mass(root: Element, f: float) -> None:
    """m_c x f."""
    scale_attr(root, CART, "mass", f)


def friction(root: Element, mu: tuple[float, float]) -> None:
    """Barto et al.'s friction: Coulomb mu_c on the cart (the slider's ``frictionloss``, which
    MuJoCo solves as a constraint) and viscous mu_p at the pivot (the hinge's ``damping``:
    torque -mu_p theta_dot, integrated implicitly by mj_step's Euler unless ``eulerdamp`` is
    disabled)."""
    set_attr(root, ".//joint[@name='slider']", "frictionloss", mu[0])
    set_attr(root, ".//joint[@name='hinge']", "damping", mu[1])


def timestep(root: Element, dt: float) -> None:
    set_attr(root, "option", "timestep", dt)


def integrator(root: Element, name: str) -> None:
    set_attr(root, "option", "integrator", name)


SUBSTEPS = 10
OBS_SD = (0.02, 0.02, math.radians(0.5), math.radians(5.0))  # m, m/s, rad, rad/s
FORCE_SD = 2.0  # N
VARIANTS = (
    Variant(
        "friction",
        f"Barto et al.'s friction: cart mu_c = {BARTO_FRICTION[0]} N (frictionloss), pole pivot "
        f"mu_p = {BARTO_FRICTION[1]} N m s (damping)",
        ((friction, BARTO_FRICTION),),
        axis="friction",
        size=1.0,
    ),
    Variant(
        f"substeps-{SUBSTEPS}",
        f"mj_step {SUBSTEPS} x {CartPoleParams().dt / SUBSTEPS:g} s per 0.02 s control step",
        ((timestep, CartPoleParams().dt / SUBSTEPS),),
        substeps=SUBSTEPS,
        native_only=True,
        axis="integration",
        size=1.0,
    ),
    Variant("rk4", "MuJoCo's RK4 at 0.02 s", ((integrator, "RK4"),), native_only=True, axis="integration", size=2.0),
    *(
        Variant(
            f"{name.replace('_', '-')}-{f:g}",
            f"{what} x {f:g}",
            ((edit, f),),
            axis=name.replace("_", " "),
            size=round(f - 1.0, 12),
        )
        for name, edit, what in (
            ("pole_mass", pole_mass, "pole mass"),
            ("pole_length", pole_length, "pole length"),
            ("cart_mass", cart_mass, "cart mass"),
        )
        for f in (0.8, 1.2)
    ),
    Variant(
        "random-0.2",
        "pole mass, pole length and cart mass each x U(0.8, 1.2), drawn per run from its seed",
        randomize=((pole_mass, 0.2), (pole_length, 0.2), (cart_mass, 0.2)),
        axis="randomized",
        size=0.2,
    ),
    Variant(
        f"force-noise-{FORCE_SD:g}",
        f"Gaussian force noise, sd {FORCE_SD:g} N per step",
        force_sd=FORCE_SD,
        axis="force noise",
        size=FORCE_SD,
    ),
    Variant(
        "obs-noise",
        "Gaussian observation noise before the boxes, sd 0.02 m, 0.02 m/s, 0.5 deg, 5 deg/s",
        obs_sd=OBS_SD,
        axis="observation noise",
        size=1.0,
    ),
)


def draw_policy(rec: rr.RecordingStream, path: str, Q: np.ndarray) -> None:
    import rerun as rr

    rec.log(path, rr.Tensor(Q.argmax(axis=1).reshape(1, -1), dim_names=("_", "box")))


INTEGRATOR = Setting(
    "integrator",
    "explicit",
    "CHOICE: explicit as Eqs. (13), (15) are written, or semi-implicit "
    "(velocities first, as MuJoCo's Euler; mujoco-native always is)",
    choices=INTEGRATORS,
)
ANGLE_UNIT = Setting(
    "angle_unit",
    "rad",
    "deg is the reading with degrees inside Eqs. (13)-(16) (with --physics equations, --integrator explicit)",
    choices=("rad", "deg"),
)


def check(cfg: Config) -> None:
    """The readings that go together: degrees only inside the equations as written, and
    mj_step's own (semi-implicit) integration."""
    if cfg.angle_unit == "deg" and cfg.engine.mujoco:
        raise ValueError("angle_unit deg is a reading of Eqs. (13)-(16): cart-pole with --physics equations only")
    if cfg.engine.integrator(INTEGRATORS) not in (None, cfg.integrator):
        raise ValueError(
            "mujoco-native integrates with mj_step (semi-implicit): use --physics mujoco for --integrator explicit"
        )
    if cfg.angle_unit == "deg" and cfg.integrator != "explicit":
        raise ValueError("angle_unit deg goes with integrator explicit")


SPEC = TaskSpec(
    name="cartpole",
    title="cart-pole balancing (Example 3)",
    physics=Physics(
        dt=CartPoleParams().dt,
        state_names=("x", "x_dot", "theta", "theta_dot"),
        n_states=162,
        n_actions=N_ACTIONS,
        compiled=compiled,
        choices=("equations", "mujoco", "mujoco-native"),
        integrators=INTEGRATORS,
        steps={"explicit": step, "semi-implicit": step_semi_implicit},
        params=CartPoleParams,
        mujoco=MuJoCoMap(
            model="cartpole.xml",
            joints=Joints,
            actuators=Actuators,
            bodies=("cart", "pole"),
            timestep=CartPoleParams().dt,
            set=mj_set,
            read=mj_read,
            advance={"explicit": mj_advance_explicit, "semi-implicit": mj_advance_semi_implicit},
        ),
        variants={v.name: v for v in VARIANTS},
    ),
    protocol=Protocol(
        run=protocol,
        metrics=("trials", "failed", "steps", "time_s"),
        meanings={
            "trials": "trials up to the first that balances {max_steps:,} steps ({episodes}: none did)",
            "failed": "share of runs in which no trial balanced",
            "steps": "all steps of a run",
            "time_s": MEANINGS["time_s"],
        },
        learn_episodes=lambda cfg, row: row["trials"],
        settings=(ANGLE_UNIT, INTEGRATOR),
        check=check,
    ),
    presentation=Presentation(
        state_units=("m", "m/s", "rad", "rad/s"),
        time_unit="s",
        episode_name="trials",
        action_values=FORCES,
        action_label="force [N]",
        draw_policy=draw_policy,
    ),
    defaults=Defaults(
        # The paper's rows the cart-pole does not run (adaptive-q, eql, esl) take its common alpha 0.1, gamma 0.99.
        paper=dict(
            gamma=0.99,
            alpha_b=0.01,
            gamma_b=0.99,
            alpha={"q": 0.1, "sarsa": 0.1, "adaptive-q": 0.1, "sa-q": 0.1, "eql": 0.1, "esl": 0.1},
        ),
        choices=dict(
            t0=0.001,
            t_decay=1.0,
            t_min=0.001,
            t_low=0.01,
            t_vlow=0.001,
            qtilde_high=1.0,
            dv_width=0.1,
            alpha_max=0.1,
            episodes=5000,
            max_steps=120_000,
        ),
        train=TrainDefaults(methods=("sarsa", "bq-sarsa"), runs=8, record_every=100, physics="mujoco"),
    ),
)
