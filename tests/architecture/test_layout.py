"""The layout's promises: a method is one unit added from outside the package, kernels are
compiled once per machine, MuJoCo's memory is owned by what steps on it, and the replay
record cannot be overrun."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.architecture import outside_method
from tests.architecture import outside_task
from bqlmj import methods, tasks
from bqlmj.physics import PHYSICS
from bqlmj.config import default_config
from bqlmj.kernel import UNTIL_TERMINATIONS
from bqlmj.methods import Method
from bqlmj.learner import Learner, Task, run
from tests import ROOT
from tests.learning.test_learners import N_CHAIN, chain_observe, chain_reset, chain_step, q_star

# --- a method with a hyperparameter of its own, registered from outside (outside_method.py) ------


@pytest.fixture
def eps_q():
    methods.register(outside_method.METHOD)
    yield outside_method.METHOD
    del methods.REGISTRY[outside_method.METHOD.name]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["eps-q", "bq-eps-q"])
def test_a_method_registered_from_outside_learns_q_star(eps_q, name):
    assert name in methods.names()
    cfg = default_config("cliffwalk", name, alpha=0.5, gamma=0.9, alpha_b=0.5, gamma_b=0.9, epsilon=0.5, max_steps=1000)
    learner = Learner(
        cfg, Task("chain", chain_step, np.zeros(1), chain_observe, chain_reset, N_CHAIN, 2, 1), np.random.default_rng(1)
    )
    learner.phase("learn", 4000, rule=UNTIL_TERMINATIONS, target=4000)
    np.testing.assert_allclose(learner.Q, q_star(0.9), atol=1e-9)
    result = run(default_config("cliffwalk", name), 0, 3)  # and the paper's protocol takes it
    assert result["TS"] >= 49


@pytest.mark.slow  # over 5 s (issue 34: the fast tier under 2 min)
def test_a_methods_own_hyperparameter_reaches_config_cli_presets_and_summary(eps_q, tmp_path, capsys):
    from bqlmj.config import check_preset
    from bqlmj.train import build_parser, main

    assert default_config("cliffwalk", "eps-q").epsilon == 0.1  # its declared default
    assert default_config("cliffwalk", "eps-q", epsilon=0.0).epsilon == 0.0
    with pytest.raises(ValueError, match=r"epsilon must be in \[0, 1\], got 2"):
        default_config("cliffwalk", "eps-q", epsilon=2)
    assert "--epsilon EPSILON probability of a uniformly random action" in " ".join(
        build_parser("cliffwalk").format_help().split()
    )
    check_preset({"tasks": {"cliffwalk": {"methods": {"eps-q": {"epsilon": 0.2}}}}}, "a preset")
    out = tmp_path / "r"
    args = ["cliffwalk", "--method", "eps-q", "--runs", "1", "--workers", "1", "--no-record", "--out", str(out)]
    assert main([*args, "--epsilon", "0.5", "--episodes", "3"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["eps-q"]["epsilon"] == 0.5
    capsys.readouterr()


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match="unknown method 'eps-q'"):
        default_config("cliffwalk", "eps-q")
    with pytest.raises(ValueError, match="cannot be named"):
        methods.register(Method("bq-x", "", False, None, None, None, None, None))
    clash = dataclasses.replace(
        outside_method.METHOD, name="eps-q2", settings=(dataclasses.replace(outside_method.EPSILON, name="alpha"),)
    )
    with pytest.raises(ValueError, match="'alpha' is declared twice, differently"):
        methods.register(clash)
    assert "eps-q2" not in methods.REGISTRY


# --- compiled once per machine -------------------------------------------------------------

PROBE = """
import json, sys
from bqlmj.config import default_config
from bqlmj.learner import Learner, make_task, run
cfg = default_config(sys.argv[1], "bq-sarsa", physics=sys.argv[2], episodes=5)
r = run(cfg, 0, 1)
k = Learner(cfg, make_task(cfg), None).kernel
print(json.dumps({"hits": sum(k.run_phase.stats.cache_hits.values()),
                  "misses": sum(k.run_phase.stats.cache_misses.values()), "LE": r.get("LE", r.get("trials"))}))
"""


@pytest.mark.slow
@pytest.mark.parametrize("task,physics", [("cliffwalk", "equations"), ("cartpole", "mujoco")])
def test_a_second_process_loads_the_kernel_from_disk(tmp_path, task, physics):
    import json

    env = dict(os.environ, BQLMJ_CACHE_DIR=str(tmp_path / "k"))
    first, second = (
        json.loads(
            subprocess.run(
                [sys.executable, "-c", PROBE, task, physics],
                env=env,
                text=True,
                capture_output=True,
                check=True,
                timeout=300,
            ).stdout
        )
        for _ in range(2)
    )
    assert first["misses"] == 1 and first["hits"] == 0  # compiled, then saved
    assert second["hits"] == 1 and second["misses"] == 0  # loaded: MuJoCo's addresses are not in it
    assert first["LE"] == second["LE"]


RUNS = """
import json, sys
from bqlmj.config import default_config
from bqlmj.learner import run
out = {}
for task in sys.argv[1:]:
    test = {"test_episodes": 2} if task == "mountaincar" else {}
    r = run(default_config(task, "q", physics="mujoco-native", episodes=20, **test), 0, 0, curve=True)
    out[task] = r["curve"]
print(json.dumps(out))
"""


@pytest.mark.slow
def test_cached_kernels_of_two_tasks_compiled_apart_keep_their_own_steps(tmp_path):
    """Each task's kernel compiled in a process of its own, then both loaded in one: the
    cart-pole's kernel must step the cart-pole. (Before the MuJoCo steps were named, both
    steps' machine code was `_mujoco_step.<locals>.step$N` with the same N, and the second
    kernel loaded called the first one's step: every cart-pole trial failed at step 1.)"""
    import json

    env = dict(os.environ, BQLMJ_CACHE_DIR=str(tmp_path / "k"))
    alone = {}
    for task in ("cartpole", "mountaincar"):
        alone.update(
            json.loads(
                subprocess.run(
                    [sys.executable, "-c", RUNS, task], env=env, text=True, capture_output=True, check=True, timeout=300
                ).stdout
            )
        )
    both = json.loads(
        subprocess.run(
            [sys.executable, "-c", RUNS, "mountaincar", "cartpole"],
            env=env,
            text=True,
            capture_output=True,
            check=True,
            timeout=300,
        ).stdout
    )
    assert both == alone and max(alone["cartpole"]) > 1


def test_a_corrupted_kernel_file_is_rewritten(tmp_path, monkeypatch):
    from bqlmj import kernel

    monkeypatch.setenv("BQLMJ_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(kernel, "_LOADED", {})
    task = tasks.make("cliffwalk")
    m, _ = methods.get("q")
    k = kernel.build(task, m, False)
    path = k.__file__
    text = open(path).read()
    open(path, "w").write(text[: len(text) // 2])  # a torn write
    kernel._LOADED.clear()
    k2 = kernel.build(task, m, False)
    assert open(k2.__file__).read() == text


def test_a_kernel_refuses_a_state_of_another_dimension():
    # The kernel unrolls its loops over the state to the task's DIM; a run whose state has
    # other entries would be read past its end, so run_phase refuses it before stepping.
    learner = Learner(default_config("cartpole", "q", episodes=1), tasks.make("cartpole"), np.random.default_rng(0))
    learner.run = learner.run._replace(state=np.zeros(2))
    with pytest.raises(ValueError, match="DIM entries"):
        learner.phase("learn", 1)


def test_every_compiled_call_is_typed_by_numbas_fast_path():
    # numba types an argument in C from its fingerprint; an argument it cannot fingerprint
    # (as when the Run tuple held the run's Generator) is typed in Python, ~0.1 ms on every
    # compiled call: half of a cliff-walk run's time. The generator travels on its own.
    from numba._dispatcher import compute_fingerprint

    for task in tasks.names():
        learner = Learner(default_config(task, "bq-q"), tasks.make(task), np.random.default_rng(0))
        compute_fingerprint(learner.run)  # raises NotImplementedError on the slow path
        compute_fingerprint(learner.task.p)
    for name in methods.names():
        method, _ = methods.get(name)
        hp = method.params(default_config("cliffwalk", name))
        compute_fingerprint((hp, method.new_state(hp, 48)))


# --- safety by construction ----------------------------------------------------------------

OWNER = """
import gc
import numpy as np
import mujoco
from bqlmj.tasks import backend
from bqlmj.tasks.cartpole import CartPoleParams
b = backend("cartpole", "mujoco-native", CartPoleParams())
step, p = b.step_fn, b.p
del b
gc.collect()
junk = [mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")) for _ in range(200)]
state = np.array([0.0, 0.0, 0.05, 0.0])
for _ in range(20):
    step(state, 4, p)
ref = backend("cartpole", "mujoco-native", CartPoleParams())
s2 = np.array([0.0, 0.0, 0.05, 0.0])
for _ in range(20):
    ref.step(s2, 4)
assert np.array_equal(state, s2), (state, s2)
print("ok")
"""


def test_mujoco_step_outlives_its_backend():
    out = subprocess.run([sys.executable, "-c", OWNER], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", (out.returncode, out.stderr[-2000:])


BOUNDS = """
import numpy as np
from bqlmj.config import default_config
from bqlmj import tasks
from bqlmj.learner import Learner
cfg = default_config("cliffwalk", "bq-q", max_steps=5, preset="uncalibrated")
learner = Learner(cfg, tasks.make("cliffwalk"), np.random.default_rng(0))
out = learner.phase("learn", 20, max_steps=400)  # longer episodes than the run's own cap
assert out.steps.max() > 5, out.steps
print("ok")
"""


@pytest.mark.slow
def test_replay_record_is_sized_from_the_phase_cap(tmp_path):
    env = dict(
        os.environ, NUMBA_BOUNDSCHECK="1", BQLMJ_CACHE_DIR=str(tmp_path / "k"), NUMBA_CACHE_DIR=str(tmp_path / "n")
    )
    out = subprocess.run([sys.executable, "-c", BOUNDS], capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


# --- a task with its own defaults and setting, registered from outside (outside_task.py) ------


@pytest.fixture
def chain():
    tasks.register(outside_task.SPEC)
    yield outside_task.SPEC
    del tasks.REGISTRY["chain"]


def test_a_tasks_own_defaults_and_setting_are_its_own(chain):
    assert default_config("chain", "q").episodes == 200 and default_config("cliffwalk", "q").episodes == 300
    assert default_config("chain", "q", chain_start=3).chain_start == 3
    with pytest.raises(ValueError, match="chain_start must be an integer in 0..4|chain_start must be in 0..4"):
        default_config("chain", "q", chain_start=5)
    with pytest.raises(ValueError, match="chain_start is a setting of the a 5-cell chain, not of the cliff walking"):
        default_config("cliffwalk", "q", chain_start=2)


@pytest.mark.slow
def test_a_task_registered_from_outside_runs_under_train(chain, tmp_path, capsys):
    from bqlmj.results import parse_rows
    from bqlmj.train import main

    assert main(["chain", "--workers", "1", "--out", str(tmp_path / "r"), "--no-record"]) == 0
    rows = parse_rows(tmp_path / "r" / "runs.csv")
    assert [(r["method"], r["run"]) for r in rows] == [(m, k) for m in ("q", "bq-q") for k in range(3)]
    assert all(r["TS"] == N_CHAIN for r in rows)  # the greedy policy walks the chain: 4 moves, then the exit
    assert main(["chain", "--workers", "1", "--out", str(tmp_path / "s"), "--no-record", "--chain-start", "3"]) == 0
    assert all(r["TS"] == N_CHAIN - 3 for r in parse_rows(tmp_path / "s" / "runs.csv"))  # 1 move, then the exit
    assert "LE" in capsys.readouterr().out


def test_task_constants_are_read_by_name_in_compiled_code():
    """No index constants (``G, MC, ... = range(10)``) in the task modules, and no compiled
    function reads its task's constants ``p`` by position: ``p.gravity``, not ``p[G]``."""
    import ast

    folder = ROOT / "bqlmj" / "tasks"
    found = []
    for path in sorted(folder.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
                if getattr(node.value.func, "id", "") == "range":
                    found.append(f"{path.name}:{node.lineno}: index constants")
            if isinstance(node, ast.FunctionDef) and any(getattr(d, "id", "") == "hot" for d in node.decorator_list):
                for sub in ast.walk(node):
                    if isinstance(sub, ast.Subscript) and getattr(sub.value, "id", "") == "p":
                        found.append(f"{path.name}:{sub.lineno}: {node.name} reads p by position")
    assert not found, found


# Where a name may become an object, function by function: the command line (train's parser and
# its resolution of the options), the configuration (a Config resolves its task, method and
# variant once, and the presets and checks that read them by name), the registries' own get and
# make, the envs' constructors and unpickling, the variants' command line, and the reading of a
# results folder (its task is named in its summary). Below them, code takes the objects.
EDGES = {
    "train.py": {"_defaults", "build_parser", "options", "per_task", "resolve"},
    "config.py": {
        "settings",
        "_resolved",
        "physics_variant",
        "preset_overrides",
        "paper_values",
        "default_config",
        "_check_owner",
        "validate",
    },
    "tasks/registry.py": {"make"},
    "tasks/env.py": {"__init__", "__setstate__"},  # the constructor and the unpickling: names in, objects out
    "methods/__init__.py": {"register", "get"},  # a bq- method is its base method, backward
    "variants/__init__.py": {"get"},
    "variants/__main__.py": {"write_all"},
    "tasks/vector.py": {"__init__"},
    "results.py": {"load"},
    "tasks/cliffwalk.py": {"__init__"},  # the env's constructor refuses any physics but the equations
}


def name_lookups(package: Path) -> list[str]:
    """Every place below the edges that looks a task, method or variant up by its name:
    ``tasks.get(...)``, a ``get`` imported from a registry, ``tasks.make(...)``,
    ``x.variants[...]``, a reading of the ``"bq-"`` prefix, or a physics compared by its name."""
    import ast

    found = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()
        allowed = EDGES.get(rel, set())  # the functions of the file that are edges (no file is one whole)
        tree = ast.parse(path.read_text())
        registry_get = any(
            isinstance(n, ast.ImportFrom)
            and n.module in ("bqlmj.tasks", "bqlmj.tasks.registry", "bqlmj.methods", "bqlmj.variants")
            and any(a.name == "get" for a in n.names)
            for n in ast.walk(tree)
        )

        def visit(node, function):
            for child in ast.iter_child_nodes(node):
                inner = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else function
                if inner not in allowed:
                    what = lookup(child)
                    if what:
                        found.append(f"{rel}:{child.lineno}: {what}")
                visit(child, inner)

        def lookup(n):
            if isinstance(n, ast.Call):
                f = n.func
                if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
                    if f.value.id in ("tasks", "methods", "variants") and f.attr in ("get", "make"):
                        return f"{f.value.id}.{f.attr}(...)"
                if isinstance(f, ast.Name) and f.id == "get" and registry_get:
                    return "a registry's get(...)"
                if isinstance(f, ast.Attribute) and any(
                    isinstance(a, ast.Constant) and a.value == "bq-" for a in n.args
                ):
                    return f'the "bq-" prefix read ({f.attr})'
            if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Attribute) and n.value.attr == "variants":
                return "a variant looked up by name"
            if isinstance(n, ast.Compare) and (
                any(physics_name(c) for c in (n.left, *n.comparators))
                or (
                    any(isinstance(op, (ast.Eq, ast.NotEq)) for op in n.ops)
                    and any(isinstance(c, ast.Constant) and c.value in PHYSICS for c in (n.left, *n.comparators))
                )
            ):
                return "a physics compared by its name (bqlmj.physics.Engine says what it does)"
            return None

        visit(tree, None)
    return found


def physics_name(n) -> bool:
    """A physics' name as a comparison's operand: the string, or a literal tuple, list or set of them
    (``"mujoco" in sys.modules`` compares no physics)."""
    import ast

    if isinstance(n, (ast.Tuple, ast.List, ast.Set)):
        return bool(n.elts) and all(isinstance(e, ast.Constant) and e.value in PHYSICS for e in n.elts)
    return False


def test_no_task_method_or_variant_is_looked_up_by_name_below_the_edges():
    """A run's names are resolved once, at the edges, into the objects that flow down
    (``Config.spec``, ``.algorithm``, ``.backward``, ``.physics_variant``)."""
    found = name_lookups(ROOT / "bqlmj")
    assert not found, "\n".join(found)


def test_analysis_reads_no_rule_from_a_name():
    """analysis/'s data are names (a plan's claims, a journal's cells, a ledger's rows), resolved
    through the registries where they are read; what it may not do is read a rule from a name: a
    method's backward form from its "bq-" prefix (``methods.get`` says it), or a physics compared
    by its name (its ``Engine`` says what it does)."""
    rules = ('the "bq-" prefix', "a physics compared")
    found = [f for f in name_lookups(ROOT / "analysis") if rules[0] in f or rules[1] in f]
    assert not found, "\n".join(found)


def test_the_name_lookup_check_finds_each_kind_of_lookup(tmp_path):
    (tmp_path / "below.py").write_text(
        "from bqlmj import tasks\n"
        "from bqlmj.tasks import get\n"
        "def f(cfg, spec):\n"
        "    a = tasks.get(cfg.task)\n"
        "    b = get(cfg.task)\n"
        "    c = spec.physics.variants[cfg.variant]\n"
        "    d = cfg.method.removeprefix('bq-')\n"
        "    e = cfg.physics == 'mujoco-native'\n"
        "    g = cfg.physics in ('mujoco', 'mujoco-native') or 'mujoco' in sys.modules\n"
        "    return tasks.make('cliffwalk')\n"
    )
    (tmp_path / "results.py").write_text("from bqlmj import tasks\ndef load(doc):\n    return tasks.get(doc)\n")
    assert [f.split(": ", 1)[0] for f in name_lookups(tmp_path)] == [f"below.py:{n}" for n in (4, 5, 6, 7, 8, 9, 10)]


def test_mujoco_steps_live_in_their_declared_table_not_in_module_globals():
    from bqlmj import mujoco_backend
    from bqlmj.tasks import backend, cartpole

    b = backend("cartpole", "mujoco", cartpole.CartPoleParams())
    assert b.step_fn in mujoco_backend.STEPS.values()
    assert not [n for n in vars(mujoco_backend) if n.startswith(("step_cartpole", "step_mountaincar"))]


def test_a_default_train_cartpole_compiles_its_mjcf_once_in_the_parent(tmp_path, monkeypatch):
    """The preflight check, each method's model hashes and each recording's backend share one
    MjModel per (model, variant) in the process: MuJoCo compiles the MJCF once there."""
    import mujoco

    from bqlmj import mujoco_backend
    from bqlmj.train import main

    compiled = []
    real = mujoco.MjModel.from_xml_path
    monkeypatch.setattr(mujoco_backend.mjcf, "_MODELS", {})
    monkeypatch.setattr(mujoco.MjModel, "from_xml_path", staticmethod(lambda p, *a: compiled.append(p) or real(p, *a)))
    args = [
        "cartpole",
        "--method",
        "q",
        "bq-q",
        "--runs",
        "2",
        "--episodes",
        "3",
        "--max-steps",
        "200",
        "--workers",
        "1",
    ]
    assert main([*args, "--out", str(tmp_path / "out")]) == 0
    assert len(compiled) == 1, compiled


def test_a_task_spec_is_its_name_title_and_four_documented_parts():
    """TaskSpec holds a name, a title and four parts (physics, protocol, presentation,
    defaults), each a class of its own with a docstring, not 27 flat fields; every
    registered task fills each part with its own class."""
    parts = {"physics": tasks.Physics, "protocol": tasks.Protocol, "presentation": tasks.Presentation}
    parts["defaults"] = tasks.Defaults
    assert [f.name for f in dataclasses.fields(tasks.TaskSpec)] == ["name", "title", *parts]
    for name in tasks.names():
        spec = tasks.get(name)
        for part, cls in parts.items():
            assert type(getattr(spec, part)) is cls and cls.__doc__, (name, part)
        assert type(spec.defaults.train) is tasks.TrainDefaults, name  # typed: read by attribute


def test_a_tasks_train_defaults_given_as_a_dict_become_typed():
    """A task written before TrainDefaults (its train defaults a dict of the four) still
    registers: the dict becomes a TrainDefaults, its methods a tuple."""
    d = tasks.Defaults(paper={}, choices={}, train=dict(methods=["q"], runs=3, record_every=5, physics="equations"))
    assert d.train == tasks.TrainDefaults(methods=("q",), runs=3, record_every=5, physics="equations")
    with pytest.raises(TypeError):
        tasks.Defaults(paper={}, choices={}, train=dict(methods=None, runs=3))


def test_a_tasks_compiled_functions_take_the_settings_it_reads_and_no_other():
    """No task accepts a reading that is another's: the angle unit is the cart-pole's alone,
    and the cliff walk, with one physics, reads nothing."""
    assert tasks.reads(tasks.get("cliffwalk")) == ()
    assert tasks.reads(tasks.get("mountaincar")) == ("physics", "model_file", "integrator", "variant")
    assert tasks.reads(tasks.get("cartpole")) == ("physics", "model_file", "integrator", "variant", "angle_unit")
    with pytest.raises(ValueError, match="read no 'angle_unit'"):
        tasks.make("mountaincar", angle_unit="deg")
    assert tasks.make("cartpole", angle_unit="deg").step is not tasks.make("cartpole").step


def test_each_physics_is_an_engine_of_what_it_does():
    """The three physics by what they do (MuJoCo computes the dynamics; mj_step advances the
    state), the integrator mj_step forces, and the configuration's engine."""
    from bqlmj.physics import ENGINES, engine

    assert [(e.name, e.mujoco, e.native) for e in ENGINES.values()] == [
        ("equations", False, False), ("mujoco", True, False), ("mujoco-native", True, True),
    ]  # fmt: skip
    both = ("explicit", "semi-implicit")
    assert [engine(n).integrator(both) for n in PHYSICS] == [None, None, "semi-implicit"]
    assert engine("mujoco-native").integrator(("explicit",)) is None  # a task without that reading
    with pytest.raises(ValueError, match="unknown physics 'mj'; choose from equations, mujoco, mujoco-native"):
        engine("mj")
    assert default_config("cartpole", "q", physics="mujoco-native").engine is ENGINES["mujoco-native"]
    assert default_config("cartpole", "q", physics="mujoco-native").integrator == "semi-implicit"
