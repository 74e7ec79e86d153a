"""Physics variants (bqlmj.variants): each loads, is named, and changes MuJoCo's dynamics
in the direction and by the size its physics says; Barto et al.'s friction where it is
defined; noise and randomization per run and reproducible; train and reproduce run them."""

import csv
import dataclasses
import hashlib
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from bqlmj import tasks, variants
from bqlmj.variants.__main__ import write_all
from bqlmj.config import default_config
from bqlmj.mujoco_backend import load_model, model_path, model_timestep, variant_model, views
from bqlmj.tasks import backend
from bqlmj.learner import run, task_key
from bqlmj.tasks import cartpole as cp
from bqlmj.tasks import mountaincar as mc
from tests.cli import train, train_ok

CPP = cp.CartPoleParams()
MU_C, MU_P = cp.BARTO_FRICTION


def model_of(task, name):
    spec = tasks.get(task)
    v = spec.physics.variants[name]
    m = load_model(spec, variant_model(spec, None, v), model_timestep(spec, v))
    return m, mujoco.MjData(m)


def forward(m, d, state, action, p, task=cp):
    task.mj_set(state, action, p, *views(task.SPEC, d))
    mujoco.mj_forward(m, d)
    return d.qacc.copy()


def test_every_variant_loads_is_named_and_its_file_is_what_its_edits_make():
    assert write_all(check_only=True) == []  # the committed files are the edits' output
    for task in ("cartpole", "mountaincar"):
        spec = tasks.get(task)
        assert spec.physics.variants
        for name, v in spec.physics.variants.items():
            assert v.name == name and v.title and v.axis
            physics = "mujoco-native" if v.native_only else "mujoco"
            b = backend(spec, physics, spec.physics.params(), variant=name)
            assert b.p.extras.substeps == v.substeps
            if v.edits:
                m = b.model_data[0]
                assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, 0) == "world"
                assert model_path(v.file(task)).read_text().count(f"Variant {name!r}") == 1
    assert tasks.get("cliffwalk").physics.variants == {}


def test_a_stale_variant_file_is_reported(tmp_path, monkeypatch):
    import bqlmj.variants.__main__ as cli

    real = cli.model_path
    copy = tmp_path / "variants"
    copy.mkdir()
    for f in real("variants/cartpole-friction.xml").parent.iterdir():
        (copy / f.name).write_text(f.read_text())
    (copy / "cartpole-rk4.xml").write_text((copy / "cartpole-rk4.xml").read_text().replace("RK4", "Euler"))
    monkeypatch.setattr(cli, "model_path", lambda name: tmp_path / name if name.startswith("variants/") else real(name))
    assert cli.write_all(check_only=True) == [str(tmp_path / "variants/cartpole-rk4.xml")]


@pytest.mark.parametrize(
    "name, field, factor",
    [
        ("pole-mass-0.8", "mass_pole", 0.8),
        ("pole-mass-1.2", "mass_pole", 1.2),
        ("pole-length-0.8", "half_length", 0.8),
        ("pole-length-1.2", "half_length", 1.2),
        ("cart-mass-0.8", "mass_cart", 0.8),
        ("cart-mass-1.2", "mass_cart", 1.2),
    ],
)
def test_parameter_variants_are_eqs_14_16_at_their_parameters(name, field, factor):
    m, d = model_of("cartpole", name)
    p = CPP.constants()
    q = dataclasses.replace(CPP, **{field: getattr(CPP, field) * factor}).constants()
    rng = np.random.default_rng(1)
    for _ in range(100):
        s = rng.uniform([-2, -2, -0.2, -2], [2, 2, 0.2, 2])
        a = int(rng.integers(5))
        acc = forward(m, d, s, a, p)
        np.testing.assert_allclose(acc, cp.accelerations(s[2], s[3], p.forces[a], q), rtol=0, atol=1e-12)
    # The direction the physics says, from rest at theta = 0.1 rad with no force:
    base = cp.accelerations(0.1, 0.0, 0.0, p)[1]
    tilted = forward(m, d, np.array([0.0, 0.0, 0.1, 0.0]), 2, p)[1]
    if field == "half_length":  # a longer pole falls slower (theta_acc ~ 1 / l)
        assert (tilted < base) == (factor > 1) and abs(tilted / base - 1 / factor) < 0.05
    elif field == "mass_pole":  # a heavier pole falls a little faster: the free cart recoils more
        # theta_acc ~ 1 / (4/3 - (m_p / m) cos^2): m_p / m from 1/11 to 0.12/1.12 or 0.08/1.08, ~1.3 %
        assert (tilted > base) == (factor > 1) and 0.005 < abs(tilted / base - 1) < 0.02
    else:  # a heavier cart recoils less, so the pole falls a little slower; the push moves it less
        assert (tilted < base) == (factor > 1)
        push = forward(m, d, np.zeros(4), 4, p)[0]
        # upright, a push F moves the cart at F / (m_c + m_p / 4) (the pole's pivot reaction)
        assert abs(push / cp.accelerations(0.0, 0.0, 10.0, p)[0] - 1.025 / (factor + 0.025)) < 1e-9


def barto(state, force, p, mu_c, mu_p, sign=None):
    """Barto, Sutton & Anderson (1983), Eqs. (1)-(2) with friction: Coulomb mu_c sgn(x_dot)
    on the cart, viscous mu_p theta_dot at the pivot (``sign`` replaces sgn(x_dot))."""
    _, x_dot, th, th_dot = state
    g, m_c, m_p, l = p.gravity, p.mass_cart, p.mass_pole, p.half_length  # noqa: E741 (the paper's l)
    m = m_c + m_p
    sgn = np.sign(x_dot) if sign is None else sign
    s, c = math.sin(th), math.cos(th)
    th_acc = (g * s + c * (-force - m_p * l * th_dot**2 * s + mu_c * sgn) / m - mu_p * th_dot / (m_p * l)) / (
        l * (4.0 / 3.0 - m_p * c * c / m)
    )
    x_acc = (force + m_p * l * (th_dot**2 * s - th_acc * c) - mu_c * sgn) / m
    return np.array([x_acc, th_acc])


def test_barto_with_friction_reduces_to_eqs_14_16():
    rng = np.random.default_rng(2)
    p = CPP.constants()
    for _ in range(50):
        s = rng.uniform(-1, 1, 4)
        np.testing.assert_allclose(barto(s, 5.0, p, 0.0, 0.0), cp.accelerations(s[2], s[3], 5.0, p), rtol=0, atol=1e-12)


def test_friction_is_barto_where_the_cart_slides_and_mujoco_constraint_elsewhere():
    """MuJoCo's frictionloss is a soft constraint row: the solver finds f = clip(-(a0 + b v) /
    (A + R), -mu_c, mu_c), with a0 the slider's unconstrained acceleration, aref = -b v
    (b = 2 / (dmax tau), tau = max(solref[0], 2 timestep) with refsafe), A = (M^-1)_00 and
    R = (1 - d) / d * dof_invweight0 (d = solimp[0] at zero violation). Where that saturates
    against the motion (|a0 + b v| >= mu_c (A + R) with the sign of v), f = -mu_c sgn(v):
    Barto's equations hold to the solver's precision. Elsewhere |f| < mu_c, or f pushes
    along v (a deceleration stronger than the reference's b v), and the accelerations
    differ from Barto's by at most 2 mu_c M^-1 e_0; at x_dot = 0 Barto's sgn(0) = 0 gives no
    friction while MuJoCo's holds the cart against up to mu_c of force."""
    m, d = model_of("cartpole", "friction")
    assert m.dof_frictionloss[0] == MU_C and m.dof_damping[1] == MU_P
    p = CPP.constants()
    tau = max(m.dof_solref[0, 0], 2 * m.opt.timestep)  # refsafe
    dmin, dmax = m.dof_solimp[0, 0], m.dof_solimp[0, 1]
    b = 2.0 / (dmax * tau)
    R = (1.0 - dmin) / dmin * m.dof_invweight0[0]
    rng = np.random.default_rng(3)
    agree = differ = 0
    for i in range(3000):
        s = rng.uniform([-2, -0.5, -0.2, -2], [2, 0.5, 0.2, 2])
        if i % 3 == 0:
            s[1] *= 1e-3  # slow slides: where the constraint may not saturate
        a = int(rng.integers(5))
        acc = forward(m, d, s, a, p)
        assert d.nefc == 1 and d.efc_type[0] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF  # a constraint row
        np.testing.assert_allclose(d.efc_R[0], R, rtol=1e-12)
        np.testing.assert_allclose(d.efc_aref[0], -b * s[1], rtol=1e-12, atol=1e-15)
        minv = np.zeros((2, 2))
        mujoco.mj_solveM(m, d, minv, np.eye(2))
        a0, A = d.qacc_smooth[0], minv[0, 0]
        f = float(np.clip(-(a0 + b * s[1]) / (A + R), -MU_C, MU_C))
        np.testing.assert_allclose(d.efc_force[0], f, rtol=1e-7, atol=1e-12)  # the derived force
        ref = barto(s, p.forces[a], p, MU_C, MU_P)
        if abs(a0 + b * s[1]) >= MU_C * (A + R) * (1 + 1e-9) and np.sign(a0 + b * s[1]) == np.sign(s[1]):
            np.testing.assert_allclose(acc, ref, rtol=0, atol=1e-10)
            agree += 1
        else:
            assert np.all(np.abs(acc - ref) <= 2 * MU_C * np.abs(minv[:, 0]) + 1e-12)
            np.testing.assert_allclose(acc, barto(s, p.forces[a], p, MU_C, MU_P, sign=-f / MU_C), rtol=0, atol=1e-10)
            differ += 1
    assert agree > 1500 and differ > 50  # both regimes were visited
    # At x_dot = 0 with a push: MuJoCo's friction resists it (-mu_c), Barto's sgn(0) gives none.
    s = np.array([0.0, 0.0, 0.0, 0.0])
    acc = forward(m, d, s, 4, p)
    np.testing.assert_allclose(d.efc_force[0], -MU_C, rtol=1e-9)
    np.testing.assert_allclose(
        acc - barto(s, 10.0, p, MU_C, MU_P),
        barto(s, 10.0, p, MU_C, 0.0, sign=1.0) - barto(s, 10.0, p, 0.0, 0.0),
        rtol=0,
        atol=1e-12,
    )
    # ... and at rest with no force both have none.
    forward(m, d, s, 2, p)
    assert abs(d.efc_force[0]) < 1e-15


def test_damping_is_explicit_in_mj_forward_and_implicit_in_mj_step_unless_eulerdamp_is_disabled():
    spec = tasks.get("cartpole")
    root = ET.fromstring(variants.model_text(spec, spec.physics.variants["friction"]))
    cp.friction(root, (0.0, 0.05))  # a damping large enough to see the difference (and no constraint)
    text = ET.tostring(root, encoding="unicode")
    p = CPP.constants()
    s = np.array([0.0, 0.3, 0.05, 1.5])
    out = {}
    for flag in ("enable", "disable"):
        m = mujoco.MjModel.from_xml_string(
            text.replace('<flag contact="disable" />', f'<flag contact="disable" eulerdamp="{flag}" />')
        )
        d = mujoco.MjData(m)
        acc = forward(m, d, s, 4, p)
        np.testing.assert_allclose(d.qfrc_passive, [0.0, -0.05 * s[3]], rtol=1e-12)  # explicit in qacc
        M = np.zeros((2, 2))
        mujoco.mj_fullM(m, d, M)
        implicit = np.linalg.solve(M + 0.02 * np.diag(m.dof_damping), d.qfrc_smooth + d.qfrc_constraint)
        mujoco.mj_step(m, d)
        out[flag] = d.qvel.copy()
        expect = s[[1, 3]] + 0.02 * (implicit if flag == "enable" else acc)
        np.testing.assert_allclose(d.qvel, expect, rtol=0, atol=1e-12)
    assert abs(out["enable"][1] - out["disable"][1]) > 1e-4  # the two integrations differ by h^2 b ...


def test_finer_integrations_come_closer_to_the_ode():
    from analysis.drift import ode_step

    p = CPP.constants()
    b = {
        n: backend("cartpole", "mujoco-native", CPP, integrator="semi-implicit", variant=n)
        for n in ("", "substeps-10", "rk4")
    }
    rng = np.random.default_rng(4)
    err = {n: 0.0 for n in b}
    for _ in range(200):
        s = rng.uniform([-2, -2, -0.2, -2], [2, 2, 0.2, 2])
        a = int(rng.integers(5))
        ref = s.copy()
        ode_step(ref, a, p, 200)
        for n, be in b.items():
            x = s.copy()
            be.step_fn(x, a, be.p)
            err[n] = max(err[n], float(np.abs(x - ref).max()))
    assert err["substeps-10"] < err[""] / 5  # first order: ten times smaller steps, ~ten times closer
    assert err["rk4"] < 1e-6 < err["substeps-10"]


def test_mountain_car_variants_change_eq_12_as_their_physics_says():
    p = mc.MountainCarParams().constants()
    rng = np.random.default_rng(5)
    for name, kind, size in (
        ("rolling-0.001", "rolling", 0.001),
        ("rolling-0.003", "rolling", 0.003),
        ("car-mass-1.2", "mass", 1.2),
        ("car-mass-1.5", "mass", 1.5),
    ):
        m, d = model_of("mountaincar", name)
        for _ in range(50):
            s = np.array([rng.uniform(-1.2, 0.5), rng.uniform(-0.07, 0.07)])
            a = int(rng.integers(3))
            x_acc = forward(m, d, s, a, p, mc)[0] / 3.0  # phi = 3 x + pi/2
            engine, hill = 0.001 * (a - 1), -0.0025 * math.cos(3 * s[0])
            expect = engine + hill - size * s[1] if kind == "rolling" else engine / size + hill
            assert abs(x_acc - expect) < 1e-12


@pytest.mark.slow  # over 3 s (issue 34: the fast tier under 2 min)
def test_force_and_observation_noise_have_their_stated_sizes_and_are_per_run():
    task = tasks.make("cartpole", physics="mujoco-native", integrator="semi-implicit", variant="force-noise-2")
    mine, again, other = task.for_run(0, 3), task.for_run(0, 3), task.for_run(0, 4)
    assert mine.p.extras.rng is not again.p.extras.rng

    def forces(t, n=4000):
        out = np.empty(n)
        for i in range(n):
            s = np.array([0.0, 0.0, 0.01, 0.0])
            t.step(s, 4, t.p)
            out[i] = t.p.actuators.force[0]  # the force after the step: 10 N plus the noise
        return out - 10.0

    f = forces(mine)
    assert abs(f.std() - cp.FORCE_SD) < 0.1 and abs(f.mean()) < 0.1
    np.testing.assert_array_equal(f, forces(again))  # the same run draws the same noise
    assert not np.array_equal(f[:10], forces(other, 10))
    from bqlmj.mujoco_backend import sense

    obs = tasks.make("cartpole", physics="mujoco-native", integrator="semi-implicit", variant="obs-noise").for_run(0, 0)
    s = np.array([0.1, 0.2, 0.03, 0.4])
    seen = np.array([sense(s, obs.p).copy() for _ in range(4000)])
    np.testing.assert_array_equal(s, [0.1, 0.2, 0.03, 0.4])  # the dynamics keep the true state
    np.testing.assert_allclose(seen.std(axis=0), cp.OBS_SD, rtol=0.05)
    assert np.all(np.abs(seen.mean(axis=0) - s) < 4 * np.array(cp.OBS_SD) / math.sqrt(len(seen)))  # unbiased
    assert sense(s, tasks.make("cartpole", physics="mujoco-native", integrator="semi-implicit").p) is s


@pytest.mark.slow
def test_noise_and_randomization_runs_are_reproducible_and_differ_from_the_base():
    def row(variant, k=0):
        cfg = default_config("cartpole", "q", physics="mujoco-native", variant=variant, episodes=40)
        r = run(cfg, k, 0, curve=True)
        r.pop("time_s")
        return r

    base = row("")
    for v in ("obs-noise", "force-noise-2", "random-0.2"):
        assert row(v) == row(v) != base


def test_randomized_variant_draws_each_run_from_its_seed():
    v = tasks.get("cartpole").physics.variants["random-0.2"]
    d0, d0b, d1 = variants.draw(v, 0, 0), variants.draw(v, 0, 0), variants.draw(v, 0, 1)
    assert d0 == d0b != d1 and set(d0) == {"pole_mass", "pole_length", "cart_mass"}
    assert all(0.8 <= f <= 1.2 for f in (*d0.values(), *d1.values()))
    task = tasks.make("cartpole", physics="mujoco-native", integrator="semi-implicit", variant="random-0.2").for_run(
        0, 1
    )
    m, d = task.backend.model_data
    q = dataclasses.replace(
        CPP, mass_pole=0.1 * d1["pole_mass"], half_length=0.5 * d1["pole_length"], mass_cart=1.0 * d1["cart_mass"]
    ).constants()
    s = np.array([0.0, 0.3, 0.1, -0.5])
    np.testing.assert_allclose(
        forward(m, d, s, 3, CPP.constants()), cp.accelerations(0.1, -0.5, 5.0, q), rtol=0, atol=1e-12
    )


def test_gymnasium_envs_take_a_variant():
    import gymnasium as gym

    import bqlmj  # noqa: F401 (registers the ids)

    def episode(variant, seed, steps=30, **kw):
        env = gym.make("bqlmj/CartPole-v0", physics="mujoco-native", variant=variant, **kw)
        obs, _ = env.reset(seed=seed, options={"state": (0.0, 0.0, 0.02, 0.0)})
        out = [obs]
        for t in range(steps):
            obs, r, term, trunc, info = env.step(t % 5)
            out.append(obs)
            if term:
                break
        return np.array(out), env.unwrapped.state.copy()

    base, _ = episode("", 0)
    longer, _ = episode("pole-length-1.2", 0)
    assert not np.allclose(base[:10], longer[:10])
    noisy, true = episode("obs-noise", 0)
    again, _ = episode("obs-noise", 0)
    np.testing.assert_array_equal(noisy, again)  # seeded: the same noise
    assert not np.array_equal(noisy, episode("obs-noise", 1)[0])
    assert not np.array_equal(noisy[-1], true)  # the agent sees the noisy state, the physics the true one
    np.testing.assert_array_equal(episode("friction", 0, 5)[0], episode("friction", 1, 5)[0])  # no noise: seed-free
    env = gym.make("bqlmj/MountainCar-v0", physics="mujoco", variant="car-mass-1.5")
    env.reset(seed=0, options={"state": (-0.5, 0.0)})
    v = env.step(2)[0][1]
    assert abs(v - (0.001 / 1.5 - 0.0025 * math.cos(-1.5))) < 1e-12
    with pytest.raises(ValueError, match="changes MuJoCo's physics"):
        gym.make("bqlmj/CartPole-v0", physics="equations", variant="friction")


def test_task_key_and_config_carry_the_variant():
    cfg = default_config("cartpole", "q", physics="mujoco", variant="friction")
    assert "friction" in task_key(cfg) and cfg.to_dict()["variant"] == "friction"
    for bad, msg in (
        ({"physics": "equations", "variant": "friction"}, "changes MuJoCo's physics"),
        ({"physics": "mujoco", "variant": "rk4"}, "mujoco-native"),
        ({"physics": "mujoco", "variant": "nope"}, "no physics variant 'nope'"),
        ({"physics": "mujoco", "variant": "friction", "model_file": "x.xml"}, "leave out --model-file"),
    ):
        with pytest.raises(ValueError, match=msg):
            default_config("cartpole", "q", **bad)


@pytest.mark.slow
def test_train_runs_a_variant_and_its_summary_records_it(tmp_path):
    out = tmp_path / "r"
    train_ok(
        "cartpole",
        "--physics",
        "mujoco-native",
        "--variant",
        "pole-length-1.2",
        "--method",
        "q",
        "--runs",
        "2",
        "--episodes",
        "20",
        "--no-record",
        "--workers",
        "1",
        "--out",
        str(out),
    )
    doc = json.loads((out / "summary.json").read_text())
    assert doc["variant"]["name"] == "pole-length-1.2" and doc["config"]["q"]["variant"] == "pole-length-1.2"
    f = model_path("variants/cartpole-pole-length-1.2.xml")
    assert doc["models"]["pole-length-1.2"]["files"] == {f.name: hashlib.sha256(f.read_bytes()).hexdigest()}
    for args, msg in (
        (["--variant", "nope"], "no physics variant"),
        (["--physics", "equations", "--variant", "friction"], "changes MuJoCo's physics"),
    ):
        r = train("cartpole", *args, "--runs", "1", "--no-record", "--out", str(tmp_path / "bad"))
        assert r.returncode == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_reproduce_takes_a_variant_for_the_tasks_that_have_it(tmp_path):
    from analysis.store import Context
    from analysis.reproduce import main

    ctx = Context(physics="mujoco", variant="friction")
    assert ("variant", "friction") in ctx.cell("cartpole", "q")[3]
    assert all(k != "variant" for k, _ in ctx.cell("mountaincar", "q")[3])
    for args in (["--variant", "nope"], ["--variant", "friction"], ["--physics", "mujoco", "--variant", "rk4"]):
        assert main([*args, "--out", str(tmp_path)]) == 2


@pytest.mark.slow
def test_robustness_quick_end_to_end_and_resumed_from_its_compact_journal(tmp_path):
    """The variant study's smoke test writes its report, figure and drift table; resumed from its
    committed files alone (the compact journal, as a fresh clone has it) it makes no run and writes
    the same table."""
    out = tmp_path / "rob"

    def run(*extra):
        return subprocess.run(
            [sys.executable, "-m", "analysis.robustness", "--quick", "--out", str(out), *extra],
            capture_output=True,
            text=True,
            timeout=900,
        )

    r = run()
    assert r.returncode == 0, r.stderr[-2000:]
    text = (out / "robustness.md").read_text()
    assert "Smoke test" in text and "| t6-bq-q-trials | friction |" in text
    with open(out / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(x["id"], x["variant"]) for x in rows] == [("t4-bq-q-LE", "rolling-0.003"), ("t6-bq-q-trials", "friction")]
    assert all(x["verdict"] == "smoke" for x in rows)
    assert (out / "robustness.png").stat().st_size > 10_000
    with open(out / "drift.csv") as f:
        drift = {x["integration"]: float(x["step_dtheta_ref_max"]) for x in csv.DictReader(f)}
    # against the ODE: RK4 < ten sub-steps < MuJoCo's Euler
    assert drift["rk4"] < drift["substeps-10"] < drift["semi-implicit Euler (mj_step, the base)"]
    before = (out / "robustness.csv").read_text()
    (out / "runs.jsonl").unlink()
    r = run("--resume")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resuming: 24 finished runs" in r.stderr
    assert (out / "robustness.csv").read_text() == before
    assert not (out / "runs.jsonl").exists() or not (out / "runs.jsonl").read_text()  # no run made again
