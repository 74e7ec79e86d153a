"""The vector envs equal N single envs, autoreset included (Gymnasium's next-step mode)."""

import gymnasium as gym
import numpy as np
import pytest

import bqlmj  # noqa: F401


def assert_same_info(got, want):
    """The info dicts hold the same names, each an array of the same dtype and values (the
    cart-pole's failure names are objects: None or a string)."""
    assert sorted(got) == sorted(want)
    for name in want:
        assert got[name].dtype == want[name].dtype, name
        assert got[name].tolist() == want[name].tolist(), name


@pytest.mark.parametrize(
    "env_id,limit,kw",
    [
        ("bqlmj/CartPole-v0", 40, {}),
        ("bqlmj/CartPole-v0", 40, {"integrator": "semi-implicit"}),
        ("bqlmj/MountainCar-v0", 25, {}),
        pytest.param("bqlmj/CartPole-v0", 40, {"physics": "mujoco-native"}, marks=pytest.mark.slow),
        pytest.param("bqlmj/CartPole-v0", 40, {"physics": "mujoco"}, marks=pytest.mark.slow),
        pytest.param("bqlmj/MountainCar-v0", 25, {"physics": "mujoco"}, marks=pytest.mark.slow),
        pytest.param("bqlmj/MountainCar-v0", 25, {"physics": "mujoco-native"}, marks=pytest.mark.slow),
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
        assert_same_info(got[4], want[4])
        ends += int((got[2] | got[3]).sum())
    assert ends > n  # episodes ended (by failure or the time limit) and restarted along the way


@pytest.mark.parametrize("env_id", ["bqlmj/CartPole-v0", "bqlmj/MountainCar-v0"])
def test_the_info_of_a_step_where_every_env_starts_anew_is_empty_as_syncvectorenvs(env_id):
    """With a one-step time limit every env ends on each odd step and starts anew on the next:
    SyncVectorEnv's info is then a reset's, {} (the vector env's info was always {} before);
    info=False gives {} always."""
    n = 4
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=1)
    ref = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, max_episode_steps=1) for _ in range(n)])
    vec.reset(seed=0)
    ref.reset(seed=0)
    for k in range(4):
        got, want = vec.step(np.ones(n, np.int64)), ref.step(np.ones(n, np.int64))
        assert_same_info(got[4], want[4])
        assert (got[4] == {}) == (k % 2 == 1)
    bare = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", info=False)
    bare.reset(seed=0)
    assert bare.step(np.ones(n, np.int64))[4] == {}
    with pytest.raises(ValueError, match="info must be True or False"):
        gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", info="no")


def test_vector_env_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="physics must be one of"):
        gym.make_vec("bqlmj/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point", physics="bullet")
    vec = gym.make_vec("bqlmj/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(gym.error.ResetNeeded):  # a partial first reset would leave an env without a state
        vec.reset(options={"reset_mask": np.array([True, False])})
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="reset_mask'\\] must be 2 booleans"):
        vec.reset(options={"reset_mask": np.array([1, 0])})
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


@pytest.mark.parametrize("seeded", [False, True])
@pytest.mark.parametrize("physics", ["equations", pytest.param("mujoco-native", marks=pytest.mark.slow)])
def test_a_partial_reset_is_gymnasiums_reset_mask(physics, seeded):
    """reset(options={"reset_mask": m}) against SyncVectorEnv's own partial reset of N single envs:
    the masked envs start anew from their own streams (``seeded``: reseeded, seed + i for env i),
    the others go on where they were, their streams untouched (before: a seeded partial reset
    reseeded every env, and an unmasked one diverged at its next autoreset)."""
    n, env_id = 8, "bqlmj/CartPole-v0"
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", physics=physics)
    ref = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, physics=physics) for _ in range(n)])
    vec.reset(seed=3)
    ref.reset(seed=3)
    rng = np.random.default_rng(0)
    for k in range(60):
        a = rng.integers(0, 2, n)
        got, want = vec.step(a), ref.step(a)
        for g, w in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(g, w)
        if k % 20 == 10:
            mask = rng.random(n) < 0.5
            before = got[0]
            seed = {"seed": 100 + k} if seeded else {}
            obs, _ = vec.reset(**seed, options={"reset_mask": mask})
            want_obs, _ = ref.reset(**seed, options={"reset_mask": mask})
            np.testing.assert_array_equal(obs, want_obs)
            np.testing.assert_array_equal(obs[~mask], before[~mask])  # untouched
            assert not np.array_equal(obs[mask], before[mask])


def test_render_gives_a_frame_per_env_as_the_single_env_draws_it():
    from tests.recording.test_render import renderable

    if not renderable():
        pytest.skip("no OpenGL context")
    vec = gym.make_vec(
        "bqlmj/CartPole-v0", num_envs=3, vectorization_mode="vector_entry_point", render_mode="rgb_array"
    )
    states = [[-1.0, 0, 0.1, 0], [0.0, 0, 0, 0], [1.0, 0, -0.1, 0]]
    vec.reset(options={"state": states})
    frames = vec.render()
    assert len(frames) == 3
    for state, frame in zip(states, frames):
        one = gym.make("bqlmj/CartPole-v0", render_mode="rgb_array")
        one.reset(options={"state": state})
        np.testing.assert_array_equal(frame, one.render())
        one.close()
    assert not np.array_equal(frames[0], frames[2])
    vec.close()
