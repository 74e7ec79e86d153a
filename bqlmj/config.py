"""Configuration of one experiment: a task, a method, and every setting the units declare.

The settings are not listed here: each unit declares those it reads (``bqlmj.settings``):
a method its hyperparameters (``Method.settings``), backward Q-learning its own, a task its
protocol's (``tasks.PROTOCOL`` and ``Protocol.settings``); this module adds the run's physics,
model file, variant and preset. ``settings()`` composes them; a ``Config`` holds a value for
each. ``default_config(task, method)`` resolves the values, in order: each setting's
declared default, the task's ``defaults.choices`` (bqlmj's CHOICES), the paper's values (its
``defaults.paper``: Tables 1-6), the preset, then overrides; ``validate`` rejects a value out of range
with a ValueError naming it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bqlmj import methods, tasks
from bqlmj.physics import PHYSICS, Engine, engine
from bqlmj.settings import Setting, union

RUN = (
    Setting(
        "physics",
        "equations",
        "who computes the dynamics: the paper's closed forms, MuJoCo's accelerations "
        "with the paper's integration, or MuJoCo's mj_step",
        choices=PHYSICS,
    ),
    Setting("model_file", "", "MJCF model for the mujoco physics (default: the packaged models/<task>.xml)"),
    Setting(
        "variant",
        "",
        "a MuJoCo physics variant (bqlmj.variants): friction, sub-steps, masses, noise, ... "
        "(default: none, the paper's physics)",
    ),
    Setting("preset", "uncalibrated", "the named set of open choices these defaults came from (bqlmj/presets/)"),
)


def settings() -> dict[str, Setting]:
    """Every setting a configuration holds, by name: the run's, every task's, every method's."""
    own = [tasks.get(t).protocol.settings for t in tasks.names()]
    return union([RUN, tasks.PROTOCOL, *own, methods.settings().values()])


def _rebuild(values: dict[str, Any]) -> "Config":
    return Config(**values)


class Config:
    """One experiment's task, method and settings (``settings()``), read as attributes
    (``cfg.alpha``). Immutable: ``cfg.replace(alpha=0.1)`` is a new one. A setting declared
    after the configuration was made (a unit registered later) reads as its default."""

    __slots__ = ("_values", "_objects", "_variant")

    def __init__(self, task: str, method: str, **values: Any) -> None:
        object.__setattr__(self, "_values", {"task": task, "method": method, **values})
        object.__setattr__(self, "_objects", None)
        object.__setattr__(self, "_variant", None)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._values[name]
        except KeyError:
            pass
        declared = settings().get(name)
        if declared is None:
            raise AttributeError(f"a configuration has no setting {name!r}")
        return declared.default

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a Config is immutable: use cfg.replace(...)")

    def replace(self, **changes: Any) -> "Config":
        """This configuration with ``changes``; ValueError naming an unknown setting."""
        unknown = set(changes) - {"task", "method", *settings()}
        if unknown:
            raise ValueError(f"unknown configuration field(s): {', '.join(sorted(unknown))}")
        return Config(**{**self._values, **changes})

    # The names resolved, once per configuration: the code below the command line and the
    # analysis takes these objects and looks nothing up by name.
    def _resolved(self) -> tuple[Any, ...]:
        if self._objects is None:
            object.__setattr__(self, "_objects", (tasks.get(self.task), *methods.get(self.method)))
        return self._objects

    @property
    def spec(self) -> tasks.TaskSpec:
        """The task's spec."""
        return self._resolved()[0]

    @property
    def algorithm(self) -> methods.Method:
        """The base method (``bqlmj.methods.Method``): bq-sarsa's is sarsa's."""
        return self._resolved()[1]

    @property
    def backward(self) -> bool:
        """Whether the method adds backward Q-learning (a ``bq-`` method)."""
        return self._resolved()[2]

    @property
    def base_method(self) -> str:
        return self.algorithm.name

    @property
    def engine(self) -> Engine:
        """The physics (``bqlmj.physics.Engine``): what it does, not its name."""
        return engine(self.physics)

    @property
    def physics_variant(self) -> Any:
        """The physics variant (``bqlmj.variants.Variant``), or None for the paper's physics."""
        if self._variant is None and self.variant:
            from bqlmj import variants

            object.__setattr__(self, "_variant", variants.get(self.spec, self.variant))
        return self._variant

    def to_dict(self) -> dict[str, Any]:
        """task, method and every setting's value (as summary.json holds them)."""
        return {"task": self.task, "method": self.method, **{n: getattr(self, n) for n in settings()}}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(tuple(self.to_dict().items()))

    def __repr__(self) -> str:
        return "Config(" + ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items()) + ")"

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        return _rebuild, (self._values,)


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


def load_preset(name: str) -> dict[str, Any]:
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


def _known(what: str, key: Any, allowed: Any, where: str) -> None:
    """ValueError naming an unknown key and the nearest allowed one."""
    import difflib

    if key not in allowed:
        near = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1, cutoff=0.5)
        raise ValueError(
            f"{where}: unknown {what} {key!r}"
            + (f" (did you mean {near[0]!r}?)" if near else f"; choose from {', '.join(map(str, allowed))}")
        )


def check_preset(doc: dict[str, Any], where: str) -> None:
    """Every key of a preset document known: its top level (name, description, tasks), the tasks,
    each task's "all" and "methods", the base methods and every field (a declared setting, not
    physics or preset)."""
    fields = [n for n in settings() if n not in ("physics", "preset")]
    for key in doc:
        _known("key", key, ("name", "description", "tasks"), where)
    if "tasks" not in doc:  # "no overrides" is written {"tasks": {}}: a file without it is no preset
        raise ValueError(f'{where}: a preset must have a "tasks" object (an empty one for no overrides)')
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
                _check_owner(key, task, f"{where}: tasks.{task}.{label}: ")


def preset_overrides(name: str, task: str, method: str) -> dict[str, Any]:
    """The fields preset ``name`` sets for ``method`` on ``task``."""
    entry = load_preset(name).get("tasks", {}).get(task, {})
    base = methods.get(method)[0].name
    return {**entry.get("all", {}), **entry.get("methods", {}).get(base, {})}  # keys checked by load_preset


def paper_values(spec: tasks.TaskSpec, method: str) -> dict[str, Any]:
    """The paper's values for ``method`` on the task (``Defaults.paper``): a setting's value,
    or per base method (its Tables' alpha)."""
    base = methods.get(method)[0].name
    out = {}
    for name, value in spec.defaults.paper.items():
        if not isinstance(value, dict):
            out[name] = value
        elif base in value:
            out[name] = value[base]
    return out


def default_config(task: str, method: str, preset: str = DEFAULT_PRESET, **overrides: Any) -> Config:
    """The paper's configuration of ``method`` on ``task`` under the named ``preset`` of the
    open choices, with ``overrides`` applied last."""
    spec = tasks.get(task)
    if method not in methods.names():
        raise ValueError(f"unknown method {method!r}; choose from {', '.join(methods.names())} or all")
    declared = settings()
    unknown = set(overrides) - set(declared)
    if unknown:
        raise ValueError(f"unknown configuration field(s): {', '.join(sorted(unknown))}")
    for name in overrides:  # given, even at the default value: another task's setting is refused
        _check_owner(name, task, "")
    fields = preset_overrides(preset, task, method)
    forced = engine(overrides.get("physics", declared["physics"].default)).integrator(spec.physics.integrators)
    if forced and "integrator" not in overrides:
        fields["integrator"] = forced  # mj_step integrates; the preset's reading cannot apply
    values = {
        **{n: s.default for n, s in declared.items()},
        **spec.defaults.choices,
        **paper_values(spec, method),
        "preset": preset,
        **fields,
        **overrides,
    }
    for name in (*spec.defaults.choices, *spec.defaults.paper):
        _check(name in declared, f"the {task}'s defaults name {name!r}, which no unit declares")
    cfg = Config(task, method, **values)
    validate(cfg)
    floats = {n: float(values[n]) for n, s in declared.items() if s.kind is float}
    return cfg.replace(**floats)


def _check_owner(name: str, task: str, where: str) -> None:
    """ValueError if ``name`` is a setting that other tasks declare and ``task`` does not (the
    cart-pole's integrator, the mountain car's starts, ...), given for ``task`` all the same."""
    owned = tasks.own_settings().get(name)
    if owned is not None and task not in owned[1]:
        owners = ", ".join(tasks.get(o).title for o in owned[1])
        raise ValueError(f"{where}{name} is a setting of the {owners}, not of the {tasks.get(task).title}")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def validate(cfg: Config) -> None:
    """Raise ValueError naming the first setting that is out of range, of the wrong type, or
    foreign to the task, or that the task's or the method's own check refuses."""
    _check(cfg.task in tasks.names(), f"unknown task {cfg.task!r}; choose from {', '.join(tasks.names())}")
    _check(cfg.method in methods.names(), f"unknown method {cfg.method!r}; choose from {', '.join(methods.names())}")
    spec = cfg.spec
    for s in settings().values():
        s.check(getattr(cfg, s.name))
    _check(
        cfg.physics in spec.physics.choices,
        f"the {cfg.task} has no physics {cfg.physics}: use --physics {' or '.join(spec.physics.choices)}",
    )
    _check(
        cfg.integrator in spec.physics.integrators,
        f"the {cfg.task} integrates {' or '.join(spec.physics.integrators)} only "
        "(--integrator is a reading of its equations)",
    )
    mine = {s.name for s in spec.protocol.settings}
    for name, (s, owners) in tasks.own_settings().items():
        _check(
            name in mine or getattr(cfg, name) == s.default,
            f"{name} is a setting of the {', '.join(tasks.get(o).title for o in owners)}, not of the {spec.title}",
        )
    _check(not cfg.model_file or cfg.engine.mujoco, "--model-file needs --physics mujoco or mujoco-native")
    if cfg.variant:
        from bqlmj import variants

        variants.check(spec, cfg.variant, cfg.physics, cfg.model_file)
    for check in (spec.protocol.check, cfg.algorithm.check):
        if check is not None:
            check(cfg)
