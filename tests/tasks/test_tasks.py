"""The three tasks against hand-computed values and against Gymnasium's implementations."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bqlmj  # noqa: F401 -- registers the ids
from bqlmj.tasks import cartpole, cliffwalk, mountaincar

CP = cartpole.CartPoleParams().constants()
MC = mountaincar.MountainCarParams().constants()


# --- cart-pole, Eqs. (13)-(16) ---------------------------------------------------------


def test_cartpole_accelerations_hand_computed_at_rest():
    # theta = theta_dot = 0, F = 10 N: theta_acc = -10 / ((4/3)(1.1)(0.5) - 0.05) = -600/41,
    # x_acc = (10 + 0.05 * 600/41) / 1.1 = 400/41.
    x_acc, theta_acc = cartpole.accelerations(0.0, 0.0, 10.0, CP)
    assert theta_acc == pytest.approx(-600 / 41, rel=1e-14)
    assert x_acc == pytest.approx(400 / 41, rel=1e-14)


def test_cartpole_accelerations_hand_computed_tilted():
    # theta = 30 deg, theta_dot = 2 rad/s, F = -5 N; sin = 1/2, cos = sqrt(3)/2.
    c = math.sqrt(3) / 2
    num = 1.1 * 9.8 * 0.5 - c * (-5.0 + 0.1 * 0.5 * 4.0 * 0.5)
    den = (4 / 3) * 1.1 * 0.5 - 0.1 * 0.5 * 0.75
    theta_acc = num / den
    x_acc = (-5.0 + 0.1 * 0.5 * (4.0 * 0.5 - theta_acc * c)) / 1.1
    got = cartpole.accelerations(math.pi / 6, 2.0, -5.0, CP)
    assert got[1] == pytest.approx(theta_acc, rel=1e-13)
    assert got[0] == pytest.approx(x_acc, rel=1e-13)


def test_cartpole_step_is_explicit_euler():
    # From rest, positions must not move in the first step (they use the old velocities).
    state = np.zeros(4)
    reward, terminated = cartpole.step(state, 4, CP)  # +10 N
    assert state[0] == 0.0 and state[2] == 0.0
    assert state[1] == pytest.approx(0.02 * 400 / 41, rel=1e-14)
    assert state[3] == pytest.approx(0.02 * -600 / 41, rel=1e-14)
    assert (reward, terminated) == (0.0, False)
    cartpole.step(state, 2, CP)  # 0 N: now the positions move with the step-1 velocities
    assert state[0] == pytest.approx(0.02 * 0.02 * 400 / 41, rel=1e-14)


def test_cartpole_forces_in_order():
    assert cartpole.FORCES == (-10.0, -5.0, 0.0, 5.0, 10.0)
    for a, f in enumerate(cartpole.FORCES):
        s1, s2 = np.zeros(4), np.zeros(4)
        cartpole.step(s1, a, CP)
        x_acc, _ = cartpole.accelerations(0.0, 0.0, f, CP)
        assert s1[1] == pytest.approx(0.02 * x_acc, abs=1e-15)
        del s2


@pytest.mark.parametrize("bound,index", [(2.4, 0), (math.radians(12.0), 2)])
def test_cartpole_failure_bounds_both_sides(bound, index):
    for sign in (1, -1):
        inside = np.zeros(4)
        inside[index] = sign * bound
        assert cartpole.failure_code(inside, CP) == 0  # |.| = bound is not a failure
        outside = inside.copy()
        outside[index] = sign * np.nextafter(bound, np.inf)
        assert cartpole.failure_code(outside, CP) == (1 if index == 0 else 2)
        assert cartpole.reward_of(cartpole.failure_code(outside, CP), CP) == (-10.0, True)


def _gym_cartpole():
    env = gym.make("CartPole-v1").unwrapped
    env.kinematics_integrator = "euler"
    env.reset(seed=0)
    return env


def test_cartpole_matches_gymnasium_over_random_states():
    env = _gym_cartpole()
    rng = np.random.default_rng(1)
    for _ in range(3000):
        s = rng.uniform([-2.4, -3, -0.2, -3], [2.4, 3, 0.2, 3])
        a = int(rng.integers(5))
        f = cartpole.FORCES[a]
        env.state = s.copy()
        env.steps_beyond_terminated = None
        env.force_mag = abs(f)
        env.step(1 if f > 0 else 0)
        ours = s.copy()
        _, terminated = cartpole.step(ours, a, CP)
        np.testing.assert_allclose(ours, np.asarray(env.state, dtype=np.float64), rtol=1e-12, atol=1e-12)
        gym_failed = bool(abs(env.state[0]) > env.x_threshold or abs(env.state[2]) > env.theta_threshold_radians)
        assert terminated == gym_failed


def test_cartpole_trajectory_matches_gymnasium():
    env = _gym_cartpole()
    rng = np.random.default_rng(2)
    ours = np.array([0.1, 0.0, 0.02, 0.0])
    env.state = ours.copy()
    for _ in range(200):
        a = int(rng.integers(5))
        f = cartpole.FORCES[a]
        env.force_mag = abs(f)
        env.step(1 if f > 0 else 0)
        _, term = cartpole.step(ours, a, CP)
        np.testing.assert_allclose(ours, env.state, rtol=1e-12, atol=1e-12)
        if term:
            break


def test_cartpole_reset_distribution():
    rng = np.random.default_rng(3)
    starts = np.zeros((4000, 4))
    for row in starts:
        cartpole.reset(rng, row)
    assert np.all(np.abs(starts[:, 0]) <= 0.5) and np.all(np.abs(starts[:, 2]) <= math.radians(4))
    assert np.all(starts[:, [1, 3]] == 0)
    # Uniform: the extremes are reached and the mean is near 0.
    assert starts[:, 0].max() > 0.49 and starts[:, 0].min() < -0.49
    assert abs(starts[:, 2].mean()) < 0.003


# --- mountain car, Eq. (12) ------------------------------------------------------------


def test_mountaincar_hand_computed():
    state = np.array([-0.5, 0.0])
    reward, terminated = mountaincar.step(state, 2, MC)  # F = +1
    v = 0.001 - 0.0025 * math.cos(-1.5)
    assert state[1] == pytest.approx(v, rel=1e-14)
    assert state[0] == pytest.approx(-0.5 + v, rel=1e-14)  # x moves with the new velocity
    assert (reward, terminated) == (-1.0, False)


def test_mountaincar_velocity_clip_wall_and_goal():
    s = np.array([-math.pi / 6, 0.0699])  # valley bottom: cos(3x) = 0, so v would be 0.0709
    mountaincar.step(s, 2, MC)
    assert s[1] == 0.07  # clipped
    s = np.array([-1.19, -0.05])
    mountaincar.step(s, 0, MC)
    assert s[0] == -1.2 and s[1] == 0.0  # the left wall stops the car
    s = np.array([0.49, 0.05])
    reward, terminated = mountaincar.step(s, 2, MC)
    assert s[0] == 0.5 and (reward, terminated) == (200.0, True)


def test_mountaincar_matches_gymnasium_where_bounds_agree():
    env = gym.make("MountainCar-v0").unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(4)
    compared = 0
    for _ in range(5000):
        s = np.array([rng.uniform(-1.2, 0.5), rng.uniform(-0.07, 0.07)])
        a = int(rng.integers(3))
        env.state = s.copy()
        g, _, g_term, _, _ = env.step(a)
        ours = s.copy()
        _, term = mountaincar.step(ours, a, MC)
        gx, gv = env.state
        if gx >= 0.5:  # Gymnasium clips x at 0.6, the paper at the goal 0.5
            assert term and ours[0] == 0.5
            continue
        compared += 1
        assert ours[0] == pytest.approx(gx, abs=1e-12) and ours[1] == pytest.approx(gv, abs=1e-12)
        assert term == g_term
    assert compared > 4500


# --- cliff walking ----------------------------------------------------------------------


def test_cliff_layout():
    assert cliffwalk.GOAL == 4 * 12 + 11
    assert cliffwalk.CLIFF == tuple(range(49, 59))
    assert len(cliffwalk.START_CELLS) == 49
    assert cliffwalk.BOTTOM_LEFT == 48 and 48 in cliffwalk.START_CELLS


def _move(cell, action, start=None):
    s = np.array([cell, cell if start is None else start], dtype=np.float64)
    r, t = cliffwalk.step(s, action, cliffwalk.PARAMS)
    return int(s[0]), r, t


def test_cliff_moves_walls_cliff_goal():
    assert _move(13, 0) == (1, -1.0, False)  # north
    assert _move(13, 1) == (14, -1.0, False)  # east
    assert _move(13, 2) == (25, -1.0, False)  # south
    assert _move(13, 3) == (12, -1.0, False)  # west
    assert _move(0, 0) == (0, -1.0, False) and _move(0, 3) == (0, -1.0, False)  # walls
    assert _move(11, 1) == (11, -1.0, False)
    assert _move(48, 2) == (48, -1.0, False)  # bottom wall below the start P
    assert _move(48, 1, start=5) == (5, -10.0, False)  # into the cliff: back to the start
    assert _move(37, 2, start=20) == (20, -10.0, False)
    assert _move(47, 2) == (59, 10.0, True)  # goal from above


def test_cliff_shortest_paths():
    assert cliffwalk.shortest_path_length(cliffwalk.BOTTOM_LEFT) == 13
    assert sum(cliffwalk.shortest_path_length(c) for c in cliffwalk.START_CELLS) == 397


# --- the environments ---------------------------------------------------------------

IDS = ["bqlmj/CartPole-v0", "bqlmj/MountainCar-v0", "bqlmj/CliffWalk-v0"]


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")  # infinite bounds:
# Gymnasium's own CartPole-v1 draws the same two from check_env
@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)


def test_registration():
    assert gym.spec("bqlmj/CartPole-v0").max_episode_steps == 120_000
    assert gym.spec("bqlmj/MountainCar-v0").max_episode_steps == 2500
    env = gym.make("bqlmj/CartPole-v0")
    assert env.action_space.n == 5 and env.observation_space.shape == (4,)
    assert env.observation_space.dtype == np.float64


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout(env_id):
    def rollout():
        env = gym.make(env_id)
        obs, _ = env.reset(seed=7)
        env.action_space.seed(7)
        out = [np.asarray(obs, dtype=float).copy()]
        for _ in range(300):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append(np.append(np.asarray(obs, dtype=float), r))
            if term or trunc:
                obs, _ = env.reset()
        return out

    a, b = rollout(), rollout()
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_reset_from_given_state_and_info():
    env = gym.make("bqlmj/CartPole-v0")
    obs, _ = env.reset(options={"state": [0.0, 0.0, math.radians(11.9), 3.0]})
    assert obs.tolist() == [0.0, 0.0, math.radians(11.9), 3.0]
    _, r, term, _, info = env.step(4)
    assert term and r == -10.0 and info["failed"] and info["failure"] == "theta"
    obs, _ = env.reset(options={"state": [2.39, 1.0, 0.0, 0.0]})
    _, _, term, _, info = env.step(2)
    assert term and info["failure"] == "x"
    env = gym.make("bqlmj/MountainCar-v0")
    assert env.reset(options={"state": (-0.5, 0.01)})[0].tolist() == [-0.5, 0.01]
    env = gym.make("bqlmj/CliffWalk-v0")
    assert env.reset(options={"state": 48})[0] == 48
    _, r, term, _, info = env.step(1)
    assert (r, term, info["fell"]) == (-10.0, False, True)


@pytest.mark.parametrize(
    "env_id,bad",
    [
        ("bqlmj/CartPole-v0", [0.0, 0.0, 0.3, 0.0]),  # beyond 12 deg
        ("bqlmj/CartPole-v0", [0.0, 0.0, 0.0]),
        ("bqlmj/CartPole-v0", [np.nan, 0, 0, 0]),
        ("bqlmj/MountainCar-v0", (0.5, 0.0)),  # at the goal
        ("bqlmj/MountainCar-v0", (0.0, 0.08)),
        ("bqlmj/CliffWalk-v0", 50),  # in the cliff
        ("bqlmj/CliffWalk-v0", 59),  # the goal
        ("bqlmj/CliffWalk-v0", 2.0),
    ],
)
def test_reset_rejects_invalid_state(env_id, bad):
    with pytest.raises(ValueError, match="state|start"):
        gym.make(env_id).reset(options={"state": bad})


@pytest.mark.filterwarnings("ignore:.*precision lowered by casting to float32")  # DtypeObservation's own
@pytest.mark.parametrize("physics", ["equations", "mujoco", "mujoco-native"])
def test_the_cartpoles_unbounded_velocities_are_infinite_as_in_gymnasiums_cartpole(physics):
    """The bounds were +-finfo(float64).max: observation_space.sample() raised OverflowError (single
    and vector) and DtypeObservation(env, float32) refused the env. Gymnasium's CartPole-v1 bounds
    its velocities by inf; so does bqlmj's, and both then sample and wrap."""
    import gymnasium as gym
    from gymnasium.wrappers import DtypeObservation

    ours, theirs = gym.make("bqlmj/CartPole-v0", physics=physics), gym.make("CartPole-v1")
    assert np.isinf(ours.observation_space.high[[1, 3]]).all() and np.isinf(theirs.observation_space.high[[1, 3]]).all()
    assert ours.observation_space.contains(ours.observation_space.sample())
    obs, _ = DtypeObservation(ours, np.float32).reset(seed=0)
    assert obs.dtype == np.float32 and np.isfinite(obs).all()
    vec = gym.make_vec("bqlmj/CartPole-v0", num_envs=3, vectorization_mode="vector_entry_point", physics=physics)
    assert vec.observation_space.sample().shape == (3, 4)


def test_train_has_a_version_as_the_console_script_does(capsys):
    from bqlmj import __version__
    from bqlmj.train import main

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"bqlmj {__version__}"
