"""MuJoCo's steps by the stages a model needs (bqlmj.mujoco_backend.plan_for), against MuJoCo's
whole mj_step and mj_forward, bit for bit; and the models that must take the whole call."""

from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from numba import njit

from bqlmj import mujoco_backend
from bqlmj.mujoco_backend import capi, stages
from bqlmj import tasks, variants
from bqlmj.physics import engine, model_path

SEED = 7


def combos():
    """(task, physics, variant) of every MuJoCo model and variant a run can step."""
    out = []
    for name in ("cartpole", "mountaincar"):
        spec = tasks.get(name)
        for physics in ("mujoco", "mujoco-native"):
            for v in ("", *spec.physics.variants):
                try:
                    if v:
                        variants.check(spec, v, physics)
                except ValueError:
                    continue
                out.append((name, physics, v))
    return out


def twins(task, physics, variant, model_file=None):
    """Two backends of the same physics on their own model and data (and the same noise stream):
    the first as it loads (the model's physics-only copy, its stage plan), the second on the MJCF
    model itself, drawn geoms and all, with MuJoCo's whole call."""
    spec = tasks.get(task)

    def make():
        return tasks.backend(spec, physics, spec.physics.params(), model_file, "explicit", variant).for_run(SEED, 0)

    b = make()
    with mock.patch.object(mujoco_backend, "physics_only", lambda *a: None):
        c = make()
    model, data = c.model_data
    c.p = c.p._replace(plan=stages._plan(model, data, engine(physics), stages=False))
    assert model is c.drawn and b.model_data[0] is not b.drawn
    return b, c


@njit
def _diverge(step, sense, reset, p_a, p_b, s_a, s_b, actions, rng):
    """The first step at which the twins' states differ in a bit (-1: none), from random starts
    under random actions, restarted on termination."""
    for i in range(actions.shape[0]):
        _, t_a = step(s_a, actions[i], p_a)
        _, t_b = step(s_b, actions[i], p_b)
        o_a, o_b = sense(s_a, p_a), sense(s_b, p_b)
        for j in range(s_a.shape[0]):
            if s_a.view(np.int64)[j] != s_b.view(np.int64)[j] or o_a[j] != o_b[j]:
                return i
        if t_a != t_b:
            return i
        if t_a:
            reset(rng, s_a)
            s_b[:] = s_a
    return -1


def diverge_at(task, physics, variant, steps, model_file=None):
    spec = tasks.get(task)
    b, c = twins(task, physics, variant, model_file)
    t = spec.physics.compiled()  # the task's reset (its equations)
    rng = np.random.default_rng(SEED)
    s_a = np.zeros(len(spec.physics.state_names))
    t.reset(rng, s_a)
    s_b = s_a.copy()
    actions = rng.integers(0, spec.physics.n_actions, steps)
    assert b.step_fn is c.step_fn and b.sense is c.sense
    at = _diverge(b.step_fn, b.sense, t.reset, b.p, c.p, s_a, s_b, actions, rng)
    b.check(), c.check()
    (_, d_b), (_, d_c) = b.model_data, c.model_data
    assert d_b.time == d_c.time and (d_b.time > 0) == (physics == "mujoco-native")  # mj_step's clock too
    return at, b


@pytest.mark.parametrize("task,physics,variant", [c for c in combos() if not c[2]])
def test_the_stage_plan_steps_the_models_bit_for_bit_as_mujoco_does(task, physics, variant):
    at, b = diverge_at(task, physics, variant, 100_000)
    assert b.p.plan.calls.shape[0] >= len(stages.STAGES)  # the stages, not the whole call
    assert at == -1, f"the states differ at step {at}"


@pytest.mark.slow
@pytest.mark.parametrize("task,physics,variant", [c for c in combos() if c[2]])
def test_every_variant_steps_bit_for_bit_as_mujoco_does(task, physics, variant):
    at, _ = diverge_at(task, physics, variant, 100_000)
    assert at == -1, f"the states differ at step {at}"


def _calls(b):
    names = {v: k for k, v in stages._C.items()}
    return [names[int(a)] for a in b.p.plan.calls]


STAGES = [n for n, _ in stages.STAGES]
LIMITED = STAGES[:4] + ["mj_makeConstraint"] + STAGES[4:] + ["mj_fwdConstraint"]  # friction loss, joint limits


@pytest.mark.parametrize(
    "task,physics,variant,calls,then",
    [
        ("cartpole", "mujoco", "", STAGES, ""),
        ("cartpole", "mujoco-native", "", STAGES, "euler"),  # Euler by hand: slide and hinge, no damping
        ("mountaincar", "mujoco-native", "", STAGES, "euler"),
        ("cartpole", "mujoco-native", "force-noise-2", STAGES, "euler"),
        ("cartpole", "mujoco-native", "substeps-10", STAGES, "euler"),
        ("mountaincar", "mujoco-native", "rolling-0.001", STAGES + ["mj_fwdConstraint", "mj_Euler"], ""),
        ("mountaincar", "mujoco", "rolling-0.001", STAGES, ""),  # damping is a passive force there
        ("cartpole", "mujoco-native", "friction", LIMITED + ["mj_Euler"], ""),  # friction loss is a constraint
        ("cartpole", "mujoco", "friction", LIMITED, ""),
        ("cartpole", "mujoco-native", "rk4", STAGES, "rk4"),  # mj_RungeKutta by hand: four passes
    ],
)
def test_each_model_gets_the_calls_its_step_needs(task, physics, variant, calls, then):
    spec = tasks.get(task)
    b = tasks.backend(spec, physics, spec.physics.params(), integrator="explicit", variant=variant)
    plan = b.p.plan
    assert _calls(b) == calls and (plan.euler, plan.rk4) == (then == "euler", then == "rk4")
    assert plan.smooth == ("mj_fwdConstraint" not in calls)


EQUALITY = "<equality><joint joint1='hinge' joint2='slider'/></equality></mujoco>"
SENSOR = "<sensor><jointpos name='angle' joint='hinge'/></sensor></mujoco>"


@pytest.mark.parametrize(
    "edit,reason",
    [
        (lambda x: x.replace("</mujoco>", SENSOR), "sensors"),
        (lambda x: x.replace('<flag contact="disable"/>', "").replace('contype="0" conaffinity="0"', ""), "contacts"),
        (lambda x: x.replace("</mujoco>", EQUALITY), "equality constraints"),
    ],
)
@pytest.mark.parametrize("physics,whole", [("mujoco-native", "mj_step"), ("mujoco", "mj_forward")])
def test_a_model_with_a_stage_the_path_skips_takes_the_whole_call_and_says_so_once(
    tmp_path, capsys, edit, reason, physics, whole
):
    text = edit(model_path("cartpole.xml").read_text())
    path = tmp_path / "edited.xml"
    path.write_text(text)
    spec = tasks.get("cartpole")
    for _ in range(2):
        b = tasks.backend(spec, physics, spec.physics.params(), model_file=str(path), integrator="explicit")
        assert _calls(b) == [whole]
    err = capsys.readouterr().err
    assert err.count(f"{path} has {reason}") == 1 and f"calls MuJoCo's whole {whole}" in err


def test_a_stage_list_that_misses_mujocos_bits_is_refused_at_load(monkeypatch, capsys):
    """The load-time check catches stages that do not reproduce the whole step (here, without
    the actuators' forces), whatever blockers() says."""
    monkeypatch.setattr(stages, "STAGES", tuple(s for s in stages.STAGES if s[0] != "mj_fwdActuation"))
    monkeypatch.setattr(stages, "_SAID", set())
    spec = tasks.get("cartpole")
    b = tasks.backend(spec, "mujoco-native", spec.physics.params(), integrator="explicit")
    assert _calls(b) == ["mj_step"]
    assert "whose stages differ from its whole step" in capsys.readouterr().err


def test_mujocos_timer_callback_is_off_while_bqlmj_steps():
    import ctypes

    spec = tasks.get("mountaincar")
    tasks.backend(spec, "mujoco-native", spec.physics.params())
    assert ctypes.c_void_p.in_dll(capi._LIB, "mjcb_time").value is None


def edited(tmp_path, name, old, new):
    """models/cartpole.xml with ``old`` replaced by ``new``, written to ``tmp_path``."""
    text = model_path("cartpole.xml").read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return str(path)


HINGE = '<joint name="hinge" type="hinge" axis="0 1 0"/>'


@pytest.mark.parametrize("physics", ["mujoco", "mujoco-native"])
def test_a_joint_limit_is_a_constraint_the_stage_plan_solves_bit_for_bit(tmp_path, physics):
    """A pole stopped at 0.1 rad (inside the task's 12 degrees, so the limit binds on most trials)."""
    path = edited(tmp_path, "limited.xml", HINGE, HINGE.replace("/>", ' limited="true" range="-0.1 0.1"/>'))
    at, b = diverge_at("cartpole", physics, "", 100_000, path)
    assert _calls(b) == LIMITED + (["mj_Euler"] if physics == "mujoco-native" else [])
    assert at == -1, f"the states differ at step {at}"


def test_rk4_with_a_constraint_takes_the_whole_mj_step_and_says_why(tmp_path, capsys):
    path = edited(tmp_path, "rk4-limited.xml", 'integrator="Euler"', 'integrator="RK4"')
    text = Path(path).read_text().replace(HINGE, HINGE.replace("/>", ' limited="true" range="-0.1 0.1"/>'))
    Path(path).write_text(text)
    spec = tasks.get("cartpole")
    b = tasks.backend(spec, "mujoco-native", spec.physics.params(), model_file=path, integrator="explicit")
    assert _calls(b) == ["mj_step"] and not b.p.plan.rk4
    assert "integrator RK4 with constraints" in capsys.readouterr().err


def test_the_island_stages_join_the_plan_only_where_the_lean_plan_differs(monkeypatch):
    """Where the plan without mj_island and mj_projectConstraint does not reproduce mj_step, the
    plan with them is checked next, and taken if it does."""
    tried = []

    def reproduces(model, physics, island):
        tried.append(island)
        return island

    monkeypatch.setattr(stages, "_reproduces", reproduces)
    spec = tasks.get("cartpole")
    b = tasks.backend(spec, "mujoco-native", spec.physics.params(), integrator="explicit", variant="friction")
    assert tried == [False, True]
    assert _calls(b) == STAGES[:4] + ["mj_makeConstraint", "mj_island", "mj_projectConstraint"] + LIMITED[5:] + [
        "mj_Euler"
    ]


@pytest.mark.parametrize("task", ["cartpole", "mountaincar"])
def test_the_physics_steps_a_copy_without_what_is_drawn_and_the_model_is_drawn(task):
    spec = tasks.get(task)
    b = tasks.backend(spec, "mujoco-native", spec.physics.params())
    stepped, drawn = b.model_data[0], b.drawn
    assert (stepped.ngeom, stepped.ncam, stepped.nlight) == (0, 0, 0) and drawn.ngeom >= 6 and drawn.ncam == 1
    assert stepped.nbody == drawn.nbody and np.array_equal(stepped.body_mass, drawn.body_mass)


INERTIAL = '<inertial pos="0 0 0.5" mass="0.1" diaginertia="0.008333333333333333 0.008333333333333333 1e-6"/>'


@pytest.mark.parametrize(
    "old,new",
    [
        ('<flag contact="disable"/>', ""),  # the geoms collide (their contype is 0: enabled here)
        ('inertiafromgeom="false"', 'inertiafromgeom="true"'),  # the pole's mass from its capsule
    ],
)
def test_a_model_whose_physics_reads_its_geoms_steps_itself(tmp_path, old, new):
    path = edited(tmp_path, "geoms.xml", old, new)
    if "contact" in old:
        Path(path).write_text(Path(path).read_text().replace('contype="0" conaffinity="0"', ""))
    else:
        Path(path).write_text(Path(path).read_text().replace(INERTIAL, ""))
    spec = tasks.get("cartpole")
    b = tasks.backend(spec, "mujoco-native", spec.physics.params(), model_file=path)
    assert b.model_data[0] is b.drawn and b.drawn.ngeom == 6
