"""What a Gymnasium user expects of the envs: frame rates, sizes and cameras, the MuJoCo
model and data, spec round trips, a solved threshold, and no checker trap."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import bqlmj  # noqa: F401
from bqlmj.tasks.cartpole import CartPoleParams


def test_frame_rates_are_a_videos_not_one_frame_a_second():
    assert gym.make("bqlmj/CartPole-v0").metadata["render_fps"] == 1 / CartPoleParams().dt
    assert gym.make("bqlmj/MountainCar-v0").metadata["render_fps"] == 30.0  # a step is a time unit, not 1 s


def test_frames_take_a_size_and_a_camera_and_refuse_what_the_model_cannot():
    env = gym.make("bqlmj/CartPole-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    assert env.render().shape == (48, 64, 3)
    named = gym.make("bqlmj/CartPole-v0", render_mode="rgb_array", width=64, height=48, camera="side")
    named.reset(seed=0)
    assert np.array_equal(named.render(), env.render())  # "side" is the model's camera 0
    free = gym.make("bqlmj/CartPole-v0", render_mode="rgb_array", width=64, height=48, camera=-1)
    free.reset(seed=0)
    assert not np.array_equal(free.render(), env.render())
    for kw, match in ((dict(camera="top"), "no camera 'top'"), (dict(width=4000), "offscreen buffer")):
        bad = gym.make("bqlmj/CartPole-v0", render_mode="rgb_array", **kw)
        bad.reset(seed=0)
        with pytest.raises(ValueError, match=match):
            bad.render()
    with pytest.raises(ValueError, match="height must be a positive number"):
        gym.make("bqlmj/MountainCar-v0", height=0)


@pytest.mark.parametrize("env_id", ["bqlmj/CartPole-v0", "bqlmj/MountainCar-v0"])
def test_mujoco_envs_show_the_model_and_data_they_step(env_id):
    import mujoco

    env = gym.make(env_id, physics="mujoco-native")
    env.reset(seed=3)
    for _ in range(5):
        env.step(1)
    u = env.unwrapped
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)
    assert u.data.time > 0  # the data the physics stepped, not a copy made for show
    if env_id == "bqlmj/CartPole-v0":
        assert (u.data.qpos[0], u.data.qpos[1]) == (u.state[0], u.state[2])
    assert gym.make(env_id).unwrapped.model is None  # the equations have no MuJoCo model


def test_a_spec_with_params_survives_its_json_round_trip():
    env = gym.make("bqlmj/CartPole-v0", params=CartPoleParams(mass_pole=0.2))
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.params == CartPoleParams(mass_pole=0.2)
    with pytest.raises(ValueError, match="has no field 'mass'"):
        gym.make("bqlmj/CartPole-v0", params={"mass": 1.0})


def test_the_cart_poles_threshold_is_a_trial_that_never_fails():
    env = gym.make("bqlmj/CartPole-v0")
    assert env.spec.reward_threshold == 0.0
    env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        _, r, done, _, _ = env.step(0)  # full force left: fails
        total += r
    assert total < env.spec.reward_threshold


@pytest.mark.parametrize("env_id", ["bqlmj/CartPole-v0", "bqlmj/MountainCar-v0", "bqlmj/CliffWalk-v0"])
def test_a_rejected_first_reset_does_not_break_the_first_step(env_id):
    env = gym.make(env_id)
    with pytest.raises(ValueError):
        env.reset(
            options={"state": [float("nan")] * 4 if "Cart" in env_id else [float("nan")] * 2}
            if "Cliff" not in env_id
            else {"state": -3}
        )
    env.reset(seed=0)
    assert len(env.step(0)) == 5  # Gymnasium's passive checker raised TypeError here


def test_vector_reset_takes_one_seed_per_env():
    vec = gym.make_vec("bqlmj/CartPole-v0", num_envs=3, vectorization_mode="vector_entry_point")
    listed, _ = vec.reset(seed=[7, 8, 9])
    one, _ = vec.reset(seed=7)
    assert np.array_equal(listed, one)
    with pytest.raises(ValueError, match="one int or 3 of them"):
        vec.reset(seed=[1, 2])
