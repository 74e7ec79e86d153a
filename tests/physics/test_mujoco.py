"""Dynamics equivalence: the MJCF models' MuJoCo dynamics against Eqs. (12)-(16)."""

import json
import math
import os
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bqlmj  # noqa: F401
from bqlmj import discretize, tasks
from bqlmj.config import default_config
from bqlmj.mujoco_backend import MuJoCoWarning, load_model, model_path
from bqlmj.tasks import backend
from bqlmj.learner import run
from bqlmj.tasks import cartpole, mountaincar

CPP, MCP = cartpole.CartPoleParams(), mountaincar.MountainCarParams()
# Documented bound on mujoco-native (semi-implicit Euler) against Eqs. (13)-(16): one step
# differs by dt^2 * acceleration in the positions (|theta_acc| < 20 rad/s^2 inside the
# failure band: < 0.008); see the README.
NATIVE_ONE_STEP_BOUND = 0.02**2 * 20.0


def random_cartpole_states(rng, n):
    return rng.uniform([-2.4, -3.0, -math.radians(12), -4.0], [2.4, 3.0, math.radians(12), 4.0], size=(n, 4))


@pytest.mark.parametrize("task", ["cartpole", "mountaincar"])
def test_every_element_is_named(task):
    m = load_model(tasks.get(task))
    for kind, count in [
        ("body", m.nbody),
        ("joint", m.njnt),
        ("geom", m.ngeom),
        ("actuator", m.nu),
        ("light", m.nlight),
        ("camera", m.ncam),
    ]:
        objtype = getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}")
        for i in range(1 if kind == "body" else 0, count):  # body 0 is the world
            assert mujoco.mj_id2name(m, objtype, i), f"unnamed {kind} {i} in {task}"


def test_the_task_writes_and_reads_mujoco_by_joint_and_actuator_name():
    """The cart-pole's mapping writes each state component into the joint of its name: in a
    model whose slide joint is named "hinge" and hinge "slider", x lands in the pole's hinge
    (an index into qpos would have put it in the slide joint whatever the names)."""
    from bqlmj.mujoco_backend import views

    spec = tasks.get("cartpole")
    xml = model_path("cartpole.xml").read_text()
    swapped = xml.replace('name="slider"', 'name="TMP"').replace('name="hinge"', 'name="slider"')
    swapped = swapped.replace('name="TMP"', 'name="hinge"').replace('joint="slider"', 'joint="hinge"')
    for text, x_slot in ((xml, 0), (swapped, 1)):
        m = mujoco.MjModel.from_xml_string(text)
        d = mujoco.MjData(m)
        state = np.array([0.1, 0.2, 0.3, 0.4])
        cartpole.mj_set(state, 4, CPP.constants(), *views(spec, d))
        assert d.qpos[x_slot] == 0.1 and d.qvel[x_slot] == 0.2 and d.qpos[1 - x_slot] == 0.3
        assert d.ctrl[0] == 10.0
        back = np.zeros(4)
        cartpole.mj_read(back, views(spec, d)[0], CPP.constants())
        np.testing.assert_array_equal(back, state)


def test_cartpole_model_constants():
    m = load_model(tasks.get("cartpole"))
    cart, pole = m.body("cart"), m.body("pole")
    assert cart.mass[0] == CPP.mass_cart and pole.mass[0] == CPP.mass_pole
    assert pole.ipos[2] == CPP.half_length
    assert pole.inertia[1] == pytest.approx(CPP.mass_pole * CPP.half_length**2 / 3, rel=1e-15)
    assert m.opt.timestep == CPP.dt and m.opt.gravity[2] == -CPP.gravity
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not m.dof_damping.any() and not m.dof_frictionloss.any() and not m.dof_armature.any()


def test_cartpole_accelerations_equal_eqs_14_16():
    m = load_model(tasks.get("cartpole"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for s in random_cartpole_states(rng, 1000):
        for f in cartpole.FORCES:
            d.qpos[:] = s[0], s[2]
            d.qvel[:] = s[1], s[3]
            d.ctrl[0] = f
            mujoco.mj_forward(m, d)
            x_acc, theta_acc = cartpole.accelerations(s[2], s[3], f, CPP.constants())
            assert d.qacc[0] == pytest.approx(x_acc, rel=1e-9, abs=1e-12)
            assert d.qacc[1] == pytest.approx(theta_acc, rel=1e-9, abs=1e-12)


def test_mountaincar_hill_acceleration_equals_eq_12():
    m = load_model(tasks.get("mountaincar"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for x, v in rng.uniform([-1.2, -0.07], [0.5, 0.07], size=(1000, 2)):
        for a in range(3):
            d.qpos[0], d.qvel[0], d.ctrl[0] = 3 * x + math.pi / 2, 3 * v, a - 1
            mujoco.mj_forward(m, d)
            dv = mountaincar.hill_acceleration(x, a, MCP.constants())
            assert d.qacc[0] / 3 == pytest.approx(dv, rel=1e-9, abs=1e-15)


def test_mountain_track_is_drawn_on_the_circle():
    m = load_model(tasks.get("mountaincar"))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    ends = []
    for i in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)
        if name.startswith("track_"):
            half = m.geom_size[i, 1] * d.geom_xmat[i].reshape(3, 3)[:, 2]
            for p in (d.geom_xpos[i] - half, d.geom_xpos[i] + half):
                assert math.hypot(p[0], p[2]) == pytest.approx(1 / 3, abs=1e-5)
                ends.append(math.atan2(p[0], -p[2]))
    assert min(ends) == pytest.approx(3 * -1.2 + math.pi / 2, abs=1e-4)  # left wall
    assert max(ends) == pytest.approx(3 * 0.5 + math.pi / 2, abs=1e-4)  # goal


@pytest.mark.parametrize(
    "task,params,states",
    [
        ("cartpole", CPP, lambda rng: random_cartpole_states(rng, 1000)),
        ("mountaincar", MCP, lambda rng: rng.uniform([-1.2, -0.07], [0.5, 0.07], size=(1000, 2))),
    ],
)
def test_one_step_mujoco_equals_equations(task, params, states):
    eq, mj = backend(task, "equations", params), backend(task, "mujoco", params)
    rng = np.random.default_rng(2)
    n_actions = 5 if task == "cartpole" else 3
    for s in states(rng):
        for a in range(n_actions):
            s1, s2 = s.copy(), s.copy()
            assert eq.step(s1, a) == mj.step(s2, a)
            np.testing.assert_allclose(s2, s1, rtol=1e-9, atol=1e-12)


def test_cartpole_trajectory_and_boxes_agree_for_2000_steps():
    eq, mj = backend("cartpole", "equations", CPP), backend("cartpole", "mujoco", CPP)
    rng = np.random.default_rng(3)
    s1, s2 = np.zeros(4), np.zeros(4)
    steps = 0
    while steps < 2000:
        a = int(rng.integers(5))
        f1, f2 = s1.copy(), s2.copy()
        t1, t2 = eq.step(s1, a)[1], mj.step(s2, a)[1]
        np.testing.assert_allclose(s2, s1, rtol=1e-6, atol=1e-9)
        assert t1 == t2 and discretize.box162(s1) == discretize.box162(s2)
        steps += 1
        if t1 or abs(s1[2]) > math.radians(9) or abs(s1[0]) > 2.0:  # keep away from the bounds
            s1[:] = s2[:] = [0.0, 0.0, 0.01 * rng.standard_normal(), 0.0]
        del f1, f2
    assert steps == 2000


@pytest.mark.slow
def test_mountaincar_whole_episodes_agree():
    eq, mj = backend("mountaincar", "equations", MCP), backend("mountaincar", "mujoco", MCP)
    rng = np.random.default_rng(4)
    for _ in range(5):
        s1 = np.array([rng.uniform(-1.2, 0.5), rng.uniform(-0.07, 0.07)])
        s2 = s1.copy()
        for n in range(2500):
            a = int(rng.integers(3))
            r1, t1 = eq.step(s1, a)
            r2, t2 = mj.step(s2, a)
            np.testing.assert_allclose(s2, s1, rtol=1e-6, atol=1e-9)
            assert (r1, t1) == (r2, t2) and discretize.grid11(s1) == discretize.grid11(s2)
            if t1:
                break


def test_native_cartpole_distance_is_measured_and_bounded():
    eq, nat = backend("cartpole", "equations", CPP), backend("cartpole", "mujoco-native", CPP)
    rng = np.random.default_rng(5)
    worst = 0.0
    for s in random_cartpole_states(rng, 500):
        s1, s2 = s.copy(), s.copy()
        a = int(rng.integers(5))
        eq.step(s1, a)
        nat.step(s2, a)
        # Velocities agree exactly in one step; positions differ by dt * (v_new - v_old).
        np.testing.assert_allclose(s2[[1, 3]], s1[[1, 3]], rtol=1e-9, atol=1e-12)
        worst = max(worst, float(np.max(np.abs(s2 - s1))))
    assert 0 < worst < NATIVE_ONE_STEP_BOUND
    # Over a trial from the same start and actions the two systems drift apart.
    s1, s2 = np.array([0.0, 0.0, 0.01, 0.0]), np.array([0.0, 0.0, 0.01, 0.0])
    for _ in range(20):
        eq.step(s1, 2)
        nat.step(s2, 2)
    assert 0 < abs(s1[2] - s2[2]) < 0.01


def test_semi_implicit_reading_equals_mujoco_native():
    """The semi-implicit reading of Eqs. (13)-(16) (equations, and mujoco's accelerations with
    that order) is MuJoCo's own mj_step to rounding, and differs from the explicit one."""
    eq = backend("cartpole", "equations", CPP, integrator="semi-implicit")
    mj = backend("cartpole", "mujoco", CPP, integrator="semi-implicit")
    nat = backend("cartpole", "mujoco-native", CPP)
    explicit = backend("cartpole", "equations", CPP)
    rng = np.random.default_rng(6)
    for s in random_cartpole_states(rng, 500):
        a = int(rng.integers(5))
        s1, s2, s3, s4 = s.copy(), s.copy(), s.copy(), s.copy()
        assert eq.step(s1, a) == mj.step(s2, a) == nat.step(s3, a)
        explicit.step(s4, a)
        np.testing.assert_allclose(s2, s1, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(s3, s1, rtol=1e-9, atol=1e-12)
        # By hand: velocities as Eqs. (14), (16); positions from the new velocities.
        x_acc, th_acc = cartpole.accelerations(s[2], s[3], cartpole.FORCES[a], CPP.constants())
        v, w = s[1] + 0.02 * x_acc, s[3] + 0.02 * th_acc
        np.testing.assert_allclose(s1, [s[0] + 0.02 * v, v, s[2] + 0.02 * w, w], rtol=1e-12, atol=1e-15)
        assert s1[0] != s4[0] or s[1] == v


@pytest.mark.slow
def test_learning_on_mujoco_equals_equations_until_rounding_diverges():
    # Same seed: identical per-run results on the small budget below. Over millions of
    # steps rounding-level differences (1e-16) eventually flip one Boltzmann draw or box,
    # after which the runs differ; see the README.
    for task, kw in [
        ("mountaincar", dict(episodes=20, test_episodes=5)),
        ("cartpole", dict(episodes=60, max_steps=2000, integrator="explicit")),
    ]:
        a = run(default_config(task, "bq-sarsa", physics="equations", **kw), 0, 1)
        b = run(default_config(task, "bq-sarsa", physics="mujoco", **kw), 0, 1)
        a.pop("time_s"), b.pop("time_s")
        assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)  # NaN (no TLE) equals NaN
    # The semi-implicit reading: the same trials until rounding flips one (trial 32 here).
    kw = dict(episodes=60, max_steps=2000, integrator="semi-implicit")
    a = run(default_config("cartpole", "bq-sarsa", physics="equations", **kw), 0, 1, curve=True)
    b = run(default_config("cartpole", "bq-sarsa", physics="mujoco", **kw), 0, 1, curve=True)
    assert a["curve"][:30] == b["curve"][:30]


def test_gym_env_on_mujoco():
    env = gym.make("bqlmj/CartPole-v0", physics="mujoco")
    ref = gym.make("bqlmj/CartPole-v0")
    o1, _ = env.reset(seed=3)
    o2, _ = ref.reset(seed=3)
    for _ in range(50):
        o1, r1, t1, _, _ = env.step(4)
        o2, r2, t2, _, _ = ref.step(4)
        np.testing.assert_allclose(o1, o2, rtol=1e-9, atol=1e-12)
        if t1:
            break
    gym.make("bqlmj/MountainCar-v0", physics="mujoco-native").reset(seed=0)


def test_mujoco_bad_state_is_an_error_not_a_silent_reset(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    nat = backend("cartpole", "mujoco-native", CPP)
    s = np.array([0.0, 1e12, 0.0, np.nan])
    with pytest.raises(MuJoCoWarning, match="MuJoCo's qpos is bad"):  # the stage plan has no mj_checkPos
        nat.step(s, 0)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    s = np.zeros(4)
    nat.step(s, 4)  # after the report, the backend works again


@pytest.mark.parametrize(
    "xml,fragment",
    [
        (
            "<mujoco><worldbody><body name='cart'><joint name='slider' type='slide'/>"
            "<inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/></body></worldbody></mujoco>",
            "no joint named 'hinge'",
        ),
        ("<mujoco><worldbody><bogus/></worldbody></mujoco>", "does not load"),
    ],
)
def test_wrong_or_malformed_model_is_a_clear_error(tmp_path, xml, fragment):
    f = tmp_path / "m.xml"
    f.write_text(xml)
    with pytest.raises(ValueError, match=fragment):
        load_model(tasks.get("cartpole"), f)
    with pytest.raises(ValueError, match="does not exist"):
        load_model(tasks.get("cartpole"), tmp_path / "missing.xml")


def test_models_ship_with_the_package():
    assert model_path("cartpole.xml").is_file() and model_path("mountain_car.xml").is_file()


def test_models_render_offscreen(tmp_path):
    # A picture of each model, as a check that it draws (run with MUJOCO_GL=egl).
    code = (
        "import mujoco, numpy as np, sys\n"
        "from bqlmj import tasks\nfrom bqlmj.mujoco_backend import load_model\n"
        "for task, cam in [('cartpole', 'side'), ('mountaincar', 'front')]:\n"
        "    m = load_model(tasks.get(task)); d = mujoco.MjData(m)\n"
        "    d.qpos[-1] = 0.3; mujoco.mj_forward(m, d)\n"
        "    r = mujoco.Renderer(m, 240, 320); r.update_scene(d, camera=cam); img = r.render()\n"
        "    assert img.shape == (240, 320, 3) and img.std() > 5, task\n"
        "print('ok')\n"
    )
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    if p.returncode != 0 and ("gl" in p.stderr.lower() or "egl" in p.stderr.lower()):
        pytest.skip(f"no offscreen OpenGL here: {p.stderr.strip().splitlines()[-1]}")
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr
