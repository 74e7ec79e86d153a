"""The vector envs equal N single envs, autoreset included (Gymnasium's next-step mode)."""

import gymnasium as gym
import numpy as np
import pytest

import bqlmj  # noqa: F401


@pytest.mark.parametrize(
    "env_id,limit,kw",
    [
        ("bqlmj/CartPole-v0", 40, {}),
        ("bqlmj/CartPole-v0", 40, {"integrator": "semi-implicit"}),
        ("bqlmj/MountainCar-v0", 25, {}),
    ],
)
def test_vector_env_equals_n_single_envs(env_id, limit, kw):
    n = 16
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=limit, **kw)
    ref = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, max_episode_steps=limit, **kw) for _ in range(n)])
    assert vec.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = vec.reset(seed=11)
    want, _ = ref.reset(seed=11)
    np.testing.assert_allclose(obs, want, rtol=0, atol=1e-12)
    rng = np.random.default_rng(5)
    ends = 0
    for _ in range(150):
        a = rng.integers(0, vec.single_action_space.n, n)
        got, want = vec.step(a), ref.step(a)
        for g, w in zip(got[:4], want[:4]):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-12)
        ends += int((got[2] | got[3]).sum())
    assert ends > n  # episodes ended (by failure or the time limit) and restarted along the way


def test_vector_env_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="equations only"):
        gym.make_vec("bqlmj/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point", physics="mujoco")
    vec = gym.make_vec("bqlmj/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be 2 integers"):
        vec.step(np.array([0, 5]))


@pytest.mark.parametrize("env_id", ["bqlmj/CartPole-v0", "bqlmj/MountainCar-v0"])
def test_a_step_before_the_first_reset_is_refused_as_the_single_env_refuses_it(env_id):
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    with pytest.raises(gym.error.ResetNeeded):
        envs.step(np.zeros(3, np.int64))
    with pytest.raises(gym.error.ResetNeeded):  # as gym.make's single env (OrderEnforcing) does
        gym.make(env_id).step(0)
    envs.reset(seed=0)
    envs.step(np.zeros(3, np.int64))
