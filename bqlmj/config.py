"""Configuration of one experiment: task, method, physics, every hyperparameter.

Defaults are the paper's where it gives them (alpha, gamma, alpha_b, gamma_b of
Tables 1-6; protocol sizes of Section 4) and bqlmj's named choices where it is
silent (marked CHOICE below and listed in the README). ``default_config(task,
method)`` resolves them; ``dataclasses.replace`` overrides; ``validate`` rejects
values out of range with a ValueError naming the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

from bqlmj import methods, tasks
from bqlmj.physics import PHYSICS

TASKS = tasks.names()  # the paper's three; tasks.names() also lists any registered since
from bqlmj.tasks.cartpole import INTEGRATORS  # noqa: E402 (the readings of Eqs. 13, 15)

TEST_POLICIES = ("greedy", "boltzmann")
SARSA_FORWARD = ("eq3", "eq9")  # readings of Algorithm 6's forward update
TEST_STARTS = ("drawn", "rest")  # readings of the mountain car's test starts
MAX_EPISODES, MAX_STEPS, MAX_TEST_STEPS = 10**7, 10**7, 10**15


def _f(default, help: str, choices: tuple | None = None):
    """A Config field with its one line of help (and its choices): ``train --help`` reads them."""
    return dataclasses.field(default=default, metadata={"help": help, "choices": choices})


@dataclass(frozen=True)
class Config:
    task: str
    method: str
    physics: str = _f(
        "equations",
        "who computes the dynamics: the paper's closed forms, MuJoCo's accelerations "
        "with the paper's integration, or MuJoCo's mj_step",
        PHYSICS,
    )
    model_file: str = _f("", "MJCF model for the mujoco physics (default: the packaged models/<task>.xml)")
    variant: str = _f(
        "",
        "a MuJoCo physics variant (bqlmj.variants): friction, sub-steps, masses, noise, ... "
        "(default: none, the paper's physics)",
    )
    angle_unit: str = _f("rad", "cart-pole: deg is the reading with degrees inside Eqs. (13)-(16)", ("rad", "deg"))
    integrator: str = _f(
        "explicit",
        "CHOICE (cart-pole): explicit as Eqs. (13), (15) are written, or semi-implicit "
        "(velocities first, as MuJoCo's Euler; mujoco-native always is)",
        INTEGRATORS,
    )
    preset: str = _f("uncalibrated", "the named set of open choices these defaults came from (bqlmj/presets/)")
    alpha: float = _f(0.5, "learning rate, Eqs. (1), (3); adaptive-q's initial alpha")
    gamma: float = _f(0.95, "discount, Eqs. (1), (3); adaptive-q's initial gamma")
    alpha_b: float = _f(0.5, "backward learning rate, Eq. (11)")
    gamma_b: float = _f(0.95, "backward discount, Eq. (11)")
    # CHOICE: the "temperature-dropping criterion", T_k = max(t_min, t0 * t_decay**k)
    # for episode (trial) k = 0, 1, ...; used by q, sarsa, sa-q and their bq- forms.
    t0: float = _f(1.0, "CHOICE: temperature of the first episode, T_k = max(t_min, t0 * t_decay**k)")
    t_decay: float = _f(0.98, "CHOICE: temperature decay per episode (1: constant)")
    t_min: float = _f(0.01, "CHOICE: temperature floor")
    q_init: float = _f(0.0, "CHOICE: initial value of every Q(s, a)")
    c: float = _f(1.0, "CHOICE, eql/esl: c of Eq. (4), alpha_t = min(c / VN(s), alpha_max)")
    alpha_max: float = _f(0.9, "CHOICE, eql/esl: alpha_max of Eq. (4)")
    th_p: float = _f(1.0, "CHOICE, adaptive-q: TH_P of Algorithm 3")
    th_n: float = _f(-1.0, "CHOICE, adaptive-q: TH_N of Algorithm 3")
    adaptive_c: float = _f(1.0, "CHOICE, adaptive-q: C of T(t) = C / t")
    beta: float = _f(1.0, "CHOICE, adaptive-q: beta of Algorithm 3 (>= 1)")
    k: float = _f(1.0, "CHOICE, adaptive-q: k of Algorithm 3 (>= 1)")
    nu: float = _f(0.9, "eql/esl: weighting factor nu of Eq. (7), 0 < nu < 1")
    t_low: float = _f(0.5, "CHOICE, eql/esl: T of the fuzzy consequent Low")
    t_vlow: float = _f(0.05, "CHOICE, eql/esl: T of the fuzzy consequent VLow")
    qtilde_high: float = _f(10.0, 'CHOICE, eql/esl: Q~ at which "Q~ is Low" reaches 0')
    dv_width: float = _f(1.0, "CHOICE, eql/esl: Delta V from -width (fully Neg) to +width (fully Pos)")
    replay_cutoff: bool = _f(
        False, "CHOICE: replay also after an episode cut off by its step limit (the paper: not in the mountain car)"
    )
    episodes: int = _f(300, "cliff: goal arrivals; mountain car: learning episodes; cart-pole: most trials")
    max_steps: int = _f(100_000, "step limit of a learning episode (cart-pole: the success length)")
    test_max_steps: int = _f(40, "step limit of a test episode")
    test_episodes: int = _f(40, "mountain car: test starts")
    test_policy: str = _f(
        "greedy",
        "CHOICE: how test episodes act: greedy, or boltzmann (the method's own "
        "selection at the last learning episode's temperature, no updates)",
        TEST_POLICIES,
    )
    protocol_seed: int = _f(2013, "mountain car: seed of the shared learning and test starts")
    sarsa_forward: str = _f(
        "eq3",
        "CHOICE (bq-sarsa): the forward update of Algorithm 6, Sarsa's Eq. (3), or "
        "Eq. (9) (Q-learning's max) as the algorithm writes it",
        SARSA_FORWARD,
    )
    test_starts: str = _f(
        "drawn", "CHOICE (mountain car): test from the drawn starts, or from rest (their x, v = 0)", TEST_STARTS
    )
    starts: str = _f(
        "full",
        "CHOICE (mountain car): random starts over the full state space, or valley (x ~ U(-0.6, -0.4), v = 0)",
        ("full", "valley"),
    )

    @property
    def base_method(self) -> str:
        return self.method.removeprefix("bq-")

    @property
    def backward(self) -> bool:
        return self.method.startswith("bq-")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# The paper's alpha, gamma, alpha_b, gamma_b per task and method (Tables 1-6) are each task's
# ``TaskSpec.paper``; its CHOICES (temperature schedule, fuzzy levels scaled to its Q range,
# alpha_max, protocol sizes) its ``TaskSpec.defaults``.


# Presets: named sets of the open choices, as data (bqlmj/presets/NAME.json). A preset holds,
# per task, fields for every method ("all") and per base method ("methods"; a bq- method
# takes its base method's), layered over the task's defaults. "uncalibrated" is those defaults
# themselves (no file); "paper-calibrated" is fitted by analysis/calibrate.py on the baseline rows
# (Tables 1, 3, 5) only; "literal" is that, but with what the paper writes where it
# writes it (explicit Euler, Eqs. 13 and 15).
PRESET_DIR = Path(__file__).parent / "presets"
PRESETS = ("paper-calibrated", "uncalibrated", "literal")
DEFAULT_PRESET = "paper-calibrated"


def preset_path(name: str) -> Path:
    """The file of a named preset, or ``name`` itself if it is a path to a .json file."""
    if name.endswith(".json"):
        return Path(name)
    return PRESET_DIR / f"{name}.json"


def load_preset(name: str) -> dict:
    """The preset's document; ValueError naming the problem if it is missing or malformed."""
    if not isinstance(name, str):
        raise ValueError(f"preset must be a name or a .json file, got {name!r}")
    if name == "uncalibrated":
        return {"name": name, "tasks": {}}  # the tasks' defaults as they stand
    path = preset_path(name)
    if not name.endswith(".json") and name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)} or a .json file")
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise ValueError(f"preset {name!r}: {path} cannot be read ({e.strerror or e})") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"preset {name!r}: {path} is not valid JSON ({e.msg}, line {e.lineno})") from None
    except RecursionError:
        raise ValueError(f"preset {name!r}: {path} is nested too deeply to be a preset") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("tasks", {}), dict):
        raise ValueError(f'preset {name!r}: {path} must be a JSON object with a "tasks" object')
    check_preset(doc, f"preset {name!r}")
    return doc


def _known(what: str, key, allowed, where: str) -> None:
    """ValueError naming an unknown key and the nearest allowed one."""
    import difflib

    if key not in allowed:
        near = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1, cutoff=0.5)
        raise ValueError(
            f"{where}: unknown {what} {key!r}"
            + (f" (did you mean {near[0]!r}?)" if near else f"; choose from {', '.join(map(str, allowed))}")
        )


def check_preset(doc: dict, where: str) -> None:
    """Every key of a preset document known: its top level (name, description, tasks), the tasks,
    each task's "all" and "methods", the base methods and every field (a Config field, not
    task, method or preset)."""
    fields = [f.name for f in dataclasses.fields(Config) if f.name not in ("task", "method", "preset")]
    for key in doc:
        _known("key", key, ("name", "description", "tasks"), where)
    for task, entry in doc.get("tasks", {}).items():
        _known("task", task, tasks.names(), where)
        if not isinstance(entry, dict):
            raise ValueError(f'{where}: tasks.{task} must be an object with "all" and "methods"')
        for key in entry:
            _known("key", key, ("all", "methods"), f"{where}: tasks.{task}")
        groups = [("all", entry.get("all", {}))] + [(f"methods.{m}", v) for m, v in entry.get("methods", {}).items()]
        for m in entry.get("methods", {}):
            _known("method", m, tuple(methods.REGISTRY), f"{where}: tasks.{task}")
        for label, values in groups:
            if not isinstance(values, dict):
                raise ValueError(f"{where}: tasks.{task}.{label} must be an object of fields")
            for key in values:
                _known("field", key, fields, f"{where}: tasks.{task}.{label}")


def preset_overrides(name: str, task: str, method: str) -> dict:
    """The fields preset ``name`` sets for ``method`` on ``task``."""
    entry = load_preset(name).get("tasks", {}).get(task, {})
    base = method.removeprefix("bq-")
    return {**entry.get("all", {}), **entry.get("methods", {}).get(base, {})}  # keys checked by load_preset


def default_config(task: str, method: str, preset: str = DEFAULT_PRESET, **overrides) -> Config:
    """The paper's configuration of ``method`` on ``task`` under the named ``preset`` of the
    open choices, with ``overrides`` applied last."""
    spec = tasks.get(task)
    if method not in methods.names():
        raise ValueError(f"unknown method {method!r}; choose from {', '.join(methods.names())} or all")
    paper = spec.paper
    base = method.removeprefix("bq-")
    cfg = Config(
        task=task,
        method=method,
        alpha=paper["alpha"].get(base, Config.alpha),
        gamma=paper["gamma"],
        alpha_b=paper["alpha_b"],
        gamma_b=paper["gamma_b"],
        preset=preset,
        **spec.defaults,
    )
    unknown = set(overrides) - {f.name for f in dataclasses.fields(Config)}
    if unknown:
        raise ValueError(f"unknown configuration field(s): {', '.join(sorted(unknown))}")
    fields = preset_overrides(preset, task, method)
    if task == "cartpole" and overrides.get("physics") == "mujoco-native" and "integrator" not in overrides:
        fields["integrator"] = "semi-implicit"  # mj_step integrates; the preset's reading cannot apply
    cfg = dataclasses.replace(cfg, **{**fields, **overrides})
    validate(cfg)
    floats = {f.name: float(getattr(cfg, f.name)) for f in dataclasses.fields(Config) if f.type == "float"}
    return dataclasses.replace(cfg, **floats)


def _check(ok: bool, message: str):
    if not ok:
        raise ValueError(message)


def _check_types(cfg: Config) -> None:
    kinds = {"float": (int, float), "int": (int,), "bool": (bool,), "str": (str,)}
    for f in dataclasses.fields(Config):
        v = getattr(cfg, f.name)
        ok = isinstance(v, kinds[f.type]) and (f.type == "bool" or not isinstance(v, bool))
        _check(ok, f"{f.name} must be {'a number' if f.type == 'float' else f'of type {f.type}'}, got {v!r}")


def validate(cfg: Config) -> None:
    """Raise ValueError naming the first field that is out of range or of the wrong type."""
    _check_types(cfg)
    _check(cfg.task in tasks.names(), f"unknown task {cfg.task!r}; choose from {', '.join(tasks.names())}")
    spec = tasks.get(cfg.task)
    _check(cfg.method in methods.names(), f"unknown method {cfg.method!r}; choose from {', '.join(methods.names())}")
    _check(cfg.physics in PHYSICS, f"unknown physics {cfg.physics!r}; choose from {', '.join(PHYSICS)}")
    _check(
        cfg.physics in spec.physics,
        f"the {cfg.task} has no physics {cfg.physics}: use --physics {' or '.join(spec.physics)}",
    )
    _check(cfg.angle_unit in ("rad", "deg"), f"angle_unit must be rad or deg, got {cfg.angle_unit!r}")
    _check(
        cfg.angle_unit == "rad" or (cfg.task == "cartpole" and cfg.physics == "equations"),
        "angle_unit deg is a reading of Eqs. (13)-(16): cart-pole with --physics equations only",
    )
    _check(cfg.integrator in INTEGRATORS, f"integrator must be one of {', '.join(INTEGRATORS)}, got {cfg.integrator!r}")
    _check(
        cfg.integrator in spec.integrators,
        "integrator is a reading of the cart-pole's Eqs. (13), (15); Eq. (12) fixes the mountain car's",
    )
    _check(
        cfg.task != "cartpole" or cfg.physics != "mujoco-native" or cfg.integrator == "semi-implicit",
        "mujoco-native integrates with mj_step (semi-implicit): use --physics mujoco for --integrator explicit",
    )
    _check(cfg.angle_unit == "rad" or cfg.integrator == "explicit", "angle_unit deg goes with integrator explicit")
    _check(cfg.starts in ("full", "valley"), f"starts must be full or valley, got {cfg.starts!r}")
    _check(cfg.starts == "full" or cfg.task == "mountaincar", "starts valley is a reading of the mountain car's starts")
    _check(
        cfg.sarsa_forward in SARSA_FORWARD,
        f"sarsa_forward must be one of {', '.join(SARSA_FORWARD)}, got {cfg.sarsa_forward!r}",
    )
    _check(
        cfg.sarsa_forward == "eq3" or cfg.method == "bq-sarsa",
        "sarsa_forward eq9 is a reading of Algorithm 6: method bq-sarsa only",
    )
    _check(
        cfg.test_starts in TEST_STARTS, f"test_starts must be one of {', '.join(TEST_STARTS)}, got {cfg.test_starts!r}"
    )
    _check(
        cfg.test_starts == "drawn" or cfg.task == "mountaincar", "test_starts rest is a reading of the mountain car's"
    )
    _check(
        cfg.test_policy in TEST_POLICIES,
        f"test_policy must be one of {', '.join(TEST_POLICIES)}, got {cfg.test_policy!r}",
    )
    _check(not cfg.model_file or cfg.physics != "equations", "--model-file needs --physics mujoco or mujoco-native")
    if cfg.variant:
        from bqlmj import variants

        variants.check(spec, cfg.variant, cfg.physics, cfg.model_file)
    for name in ("alpha", "alpha_b", "alpha_max"):
        v = getattr(cfg, name)
        _check(isinstance(v, (int, float)) and 0.0 < v <= 1.0, f"{name} must be in (0, 1], got {v!r}")
    for name in ("gamma", "gamma_b"):
        v = getattr(cfg, name)
        _check(isinstance(v, (int, float)) and 0.0 <= v <= 1.0, f"{name} must be in [0, 1], got {v!r}")
    for name in ("t0", "t_min", "t_low", "t_vlow", "adaptive_c", "c", "qtilde_high", "dv_width"):
        v = getattr(cfg, name)
        _check(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, f"{name} must be > 0 and finite, got {v!r}")
    _check(0.0 < cfg.t_decay <= 1.0, f"t_decay must be in (0, 1], got {cfg.t_decay!r}")
    _check(cfg.t_vlow < cfg.t_low, f"t_vlow must be below t_low, got {cfg.t_vlow!r} >= {cfg.t_low!r}")
    _check(0.0 < cfg.nu < 1.0, f"nu must be in (0, 1), got {cfg.nu!r}")
    _check(cfg.beta >= 1.0 and cfg.k >= 1.0, f"beta and k must be >= 1 (Algorithm 3), got {cfg.beta!r}, {cfg.k!r}")
    _check(
        math.isfinite(cfg.q_init) and math.isfinite(cfg.th_p) and math.isfinite(cfg.th_n),
        "q_init, th_p and th_n must be finite",
    )
    _check(cfg.th_n < cfg.th_p, f"th_n must be below th_p, got {cfg.th_n!r} >= {cfg.th_p!r}")
    # Upper bounds keep every array a run allocates (per-episode results, the replay record of
    # 40 bytes a step) within a few hundred MB, and every count within int64.
    for name, high in (("episodes", MAX_EPISODES), ("max_steps", MAX_STEPS)):
        v = getattr(cfg, name)
        _check(isinstance(v, int) and 1 <= v <= high, f"{name} must be an integer in 1..{high:,}, got {v!r}")
    _check(
        isinstance(cfg.test_max_steps, int) and 0 <= cfg.test_max_steps <= MAX_TEST_STEPS,
        f"test_max_steps must be in 0..{MAX_TEST_STEPS:,}, got {cfg.test_max_steps!r}",
    )
    _check(
        isinstance(cfg.test_episodes, int) and 0 <= cfg.test_episodes <= MAX_EPISODES,
        f"test_episodes must be in 0..{MAX_EPISODES:,}, got {cfg.test_episodes!r}",
    )
    _check(0 <= cfg.protocol_seed < 2**63, f"protocol_seed must be in 0..2**63-1, got {cfg.protocol_seed!r}")
