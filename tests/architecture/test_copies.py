"""Copies and pickles of the envs own their physics: a deepcopy or an unpickled env (in this
process or a fresh one) steps exactly as the original from the state it was copied at."""

import copy
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import bqlmj  # noqa: F401 (registers the ids)

CASES = [
    (gid, ph, "")
    for gid in ("bqlmj/CartPole-v0", "bqlmj/MountainCar-v0")
    for ph in ("equations", "mujoco", "mujoco-native")
]
CASES += [
    ("bqlmj/CartPole-v0", "mujoco-native", "force-noise-2"),
    ("bqlmj/CartPole-v0", "mujoco-native", "obs-noise"),
    ("bqlmj/CartPole-v0", "mujoco-native", "random-0.2"),
]


def _walk(env, actions):
    return np.array([env.step(int(a))[0] for a in actions])


def _started(gid, physics, variant):
    env = gym.make(gid, physics=physics, **({"variant": variant} if variant else {}))
    env.reset(seed=3)
    _walk(env, [0, 1] * 4)
    return env


@pytest.mark.parametrize("gid, physics, variant", CASES)
def test_deepcopy_and_pickle_step_as_the_original(gid, physics, variant):
    env = _started(gid, physics, variant)
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    actions = np.random.default_rng(0).integers(env.action_space.n, size=30)
    want = _walk(env, actions)
    for twin in twins:
        assert np.array_equal(_walk(twin, actions), want)


@pytest.mark.slow
@pytest.mark.parametrize("gid, physics, variant", [CASES[2], CASES[5], CASES[6]])
def test_a_pickle_steps_the_same_in_a_fresh_process(gid, physics, variant, tmp_path):
    env = _started(gid, physics, variant)
    (tmp_path / "env.pkl").write_bytes(pickle.dumps(env))
    actions = np.random.default_rng(1).integers(env.action_space.n, size=25)
    want = _walk(env, actions)
    code = (
        "import pickle, sys, numpy as np; env = pickle.load(open(sys.argv[1], 'rb')); "
        "a = [int(x) for x in sys.argv[2].split(',')]; "
        "np.save(sys.argv[3], np.array([env.step(x)[0] for x in a]))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "env.pkl"), ",".join(map(str, actions)), str(tmp_path / "out.npy")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-1000:]
    assert np.array_equal(np.load(tmp_path / "out.npy"), want)


def test_gymnasiums_pickle_check_on_every_id_and_physics():
    from gymnasium.utils.env_checker import data_equivalence

    for gid, physics, _ in CASES[:6] + [("bqlmj/CliffWalk-v0", None, "")]:
        env = gym.make(gid, **({"physics": physics} if physics else {}))
        twin = pickle.loads(pickle.dumps(env))
        assert data_equivalence(env.reset(seed=0), twin.reset(seed=0))
        for a in [0, 1, 0, 1, 1]:
            assert data_equivalence(env.step(a), twin.step(a)), (gid, physics)
