"""Barto's 162 boxes and the mountain car's 11 x 11 grid, boundary by boundary."""

import math

import gymnasium as gym
import numpy as np
import pytest

import bqlmj  # noqa: F401
from bqlmj.discretize import BoxDiscretizer, GridDiscretizer, box162, grid11

BELOW = lambda v: np.nextafter(v, -np.inf)  # noqa: E731


def box_of(x=0.0, x_dot=0.0, theta_deg=None, theta_dot_deg=None, theta=0.0, theta_dot=0.0):
    if theta_deg is not None:
        theta = math.radians(theta_deg)
    if theta_dot_deg is not None:
        theta_dot = math.radians(theta_dot_deg)
    return box162(np.array([x, x_dot, theta, theta_dot]))


def digits(box):
    """(ix, ixdot, itheta, ithetadot) of pole.c's index ix + 3 ixdot + 9 itheta + 54 ithetadot."""
    return box % 3, box // 3 % 3, box // 9 % 6, box // 54


@pytest.mark.parametrize("boundary,low,high", [(-0.8, 0, 1), (0.8, 1, 2)])
def test_x_boundaries(boundary, low, high):
    assert digits(box_of(x=BELOW(boundary)))[0] == low
    assert digits(box_of(x=boundary))[0] == high  # strict <: the boundary belongs above


@pytest.mark.parametrize("boundary,low,high", [(-0.5, 0, 1), (0.5, 1, 2)])
def test_x_dot_boundaries(boundary, low, high):
    assert digits(box_of(x_dot=BELOW(boundary)))[1] == low
    assert digits(box_of(x_dot=boundary))[1] == high


@pytest.mark.parametrize("deg,low,high", [(-6, 0, 1), (-1, 1, 2), (0, 2, 3), (1, 3, 4), (6, 4, 5)])
def test_theta_boundaries(deg, low, high):
    b = math.radians(deg)
    assert digits(box_of(theta=BELOW(b)))[2] == low
    assert digits(box_of(theta=b))[2] == high


@pytest.mark.parametrize("deg,low,high", [(-50, 0, 1), (50, 1, 2)])
def test_theta_dot_boundaries(deg, low, high):
    b = math.radians(deg)
    assert digits(box_of(theta_dot=BELOW(b)))[3] == low
    assert digits(box_of(theta_dot=b))[3] == high


def test_pole_c_index_formula_and_all_162_boxes_occur():
    xs, xds = [-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]
    ths = [-8.0, -3.0, -0.5, 0.5, 3.0, 8.0]
    tds = [-60.0, 0.0, 60.0]
    seen = set()
    for ix, x in enumerate(xs):
        for ixd, xd in enumerate(xds):
            for it, th in enumerate(ths):
                for itd, td in enumerate(tds):
                    b = box_of(x, xd, theta_deg=th, theta_dot_deg=td)
                    assert b == ix + 3 * ixd + 9 * it + 54 * itd
                    seen.add(b)
    assert seen == set(range(162))


def test_grid_end_points_and_bins():
    assert grid11(np.array([-1.2, -0.07])) == 0
    assert grid11(np.array([0.5, 0.07])) == 120  # closed upper ends fall in bin 10
    width_x, width_v = 1.7 / 11, 0.14 / 11
    for i in range(1, 11):
        x_edge = -1.2 + i * width_x
        assert grid11(np.array([x_edge + 1e-9, 0.0])) // 11 == i
        assert grid11(np.array([x_edge - 1e-9, 0.0])) // 11 == i - 1
        v_edge = -0.07 + i * width_v
        assert grid11(np.array([-1.2, v_edge + 1e-12])) % 11 == i
        assert grid11(np.array([-1.2, v_edge - 1e-12])) % 11 == i - 1


def test_all_121_cells_occur():
    xs = np.linspace(-1.2, 0.5, 200)
    vs = np.linspace(-0.07, 0.07, 200)
    cells = {grid11(np.array([x, v])) for x in xs for v in vs}
    assert cells == set(range(121))


def test_wrappers():
    env = BoxDiscretizer(gym.make("bqlmj/CartPole-v0"))
    assert env.observation_space.n == 162
    obs, _ = env.reset(options={"state": [0.0, 0.0, math.radians(3.0), 0.0]})
    assert obs == 1 + 3 * 1 + 9 * 4 + 54 * 1
    env = GridDiscretizer(gym.make("bqlmj/MountainCar-v0"))
    assert env.observation_space.n == 121
    obs, _ = env.reset(options={"state": (-1.2, -0.07)})
    assert obs == 0


@pytest.mark.parametrize(
    "env_id,wrapper,n", [("bqlmj/CartPole-v0", BoxDiscretizer, 162), ("bqlmj/MountainCar-v0", GridDiscretizer, 121)]
)
def test_wrapped_envs_fit_the_ecosystem(env_id, wrapper, n):
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = wrapper(gym.make(env_id))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env's note that it was handed a wrapper
        check_env(env, skip_render_check=True)
    again = env.spec.make()  # the wrapper is in the spec, so the spec rebuilds it
    assert isinstance(again, wrapper) and again.observation_space == gym.spaces.Discrete(n)
    obs, _ = again.reset(seed=0)
    assert 0 <= obs < n


@pytest.mark.parametrize(
    "wrapper,env_id",
    [
        (GridDiscretizer, "bqlmj/CartPole-v0"),
        (BoxDiscretizer, "bqlmj/MountainCar-v0"),
        (BoxDiscretizer, "bqlmj/CliffWalk-v0"),
    ],
)
def test_a_discretizer_on_the_wrong_env_is_a_clear_error(wrapper, env_id):
    with pytest.raises(ValueError, match="quantizes the"):
        wrapper(gym.make(env_id))


def test_envs_name_their_physics():
    assert gym.make("bqlmj/CartPole-v0", physics="mujoco").unwrapped.physics == "mujoco"
    assert gym.make("bqlmj/CartPole-v0").unwrapped.metadata["render_fps"] == pytest.approx(50.0)  # 1 / 0.02 s
    with pytest.raises(ValueError, match="the cliff walk has no physics"):
        gym.make("bqlmj/CliffWalk-v0", physics="mujoco")
