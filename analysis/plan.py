"""The confirmatory plan (``analysis/plan.toml``): read, checked, hashed, and the seed it fixes.

The plan fixes, before the run that decides, every claim (table, metric, direction, the
paper's means), its family, the test and its alpha, the runs per claim, the decision rule
with its margins and scale, and the calibration's columns, weights and readings. The
confirmatory run's root seed is derived from the plan file's sha256, so a changed plan
means new seeds and no plan can be tuned to a seed. ``frozen_in`` names the commit that
holds the file as it is (none while it is edited or uncommitted).
"""

from __future__ import annotations

import hashlib
import math
import subprocess
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

PLAN = Path(__file__).with_name("plan.toml")
KINDS = ("shift", "always")
DIRECTIONS = ("lower", "higher")


@dataclass(frozen=True)
class Claim:
    id: str
    family: str
    table: int
    task: str
    metric: str
    a: str
    b: str
    direction: str
    paper_a: float
    paper_b: float
    runs: int
    paper_sd_a: float = math.nan  # the paper's Std. of a's and b's metric, where it prints one (LE, trials)
    paper_sd_b: float = math.nan
    a_over: dict = field(default_factory=dict)  # overrides of a's configuration the claim states
    b_over: dict = field(default_factory=dict)
    kind: str = "shift"  # "always": every run of a at the metric's best value
    testable: bool = True
    reason: str = ""  # why not testable here, when declared so in advance

    @property
    def paper_effect(self) -> float:
        """The paper's raw difference of means, a - b."""
        return self.paper_a - self.paper_b

    def text(self) -> str:
        over = "".join(f", {k} {v}" for k, v in self.a_over.items())
        if self.kind == "always":
            return f"{self.task}: {self.a}{over} always at the best {self.metric} (every run), unlike {self.b}"
        return f"{self.task}: {self.a}{over} {self.direction} {self.metric} than {self.b}"


@dataclass(frozen=True)
class Trend:
    id: str
    family: str
    figure: int
    task: str
    metric: str
    axis: str  # alpha_b or gamma_b
    better: str  # "smaller" or "bigger": the axis values the paper says do better
    direction: str  # the metric's better side: "lower" or "higher"
    runs: int

    def text(self) -> str:
        return f"Fig. {self.figure} ({self.task}): {self.metric} better when {self.axis} is {self.better}"


@dataclass(frozen=True)
class Frozen:
    """What every plan fixed before the runs that decide is: its file, the file's sha256 (the
    stamp of its runs' folder; the confirmatory plan's seed) and its TOML, with its ``[test]``;
    ``frozen_in()`` names the commit that holds it as it is. The confirmatory plan (``Plan``),
    the variant study (``robustness.Study``) and the survival campaign (``survival.Survival``)
    are each one."""

    path: Path
    sha256: str
    doc: dict

    @property
    def test(self) -> dict:
        return self.doc["test"]

    def frozen_in(self) -> str | None:
        return frozen_in(self.path)


@dataclass(frozen=True)
class Plan(Frozen):
    claims: tuple[Claim, ...]
    trends: tuple[Trend, ...]

    @property
    def seed(self) -> int:
        return seed_of(self.sha256)

    @property
    def rule(self) -> dict:
        return self.doc["rule"]

    @property
    def best(self) -> dict:
        return self.doc["best"]

    @property
    def families(self) -> dict:
        return self.doc["families"]

    @property
    def physics(self) -> tuple[str, ...]:
        """The primary physics, each run at the plan's counts (v3: equations and mujoco-native)."""
        p = self.doc["physics"]
        return (p,) if isinstance(p, str) else tuple(p)

    @property
    def sd(self) -> str:
        """The deciding sd: "delta" (v4: closed forms, no resampling) or "bootstrap" (v1-v3)."""
        return self.test.get("sd", "bootstrap")

    @property
    def knife_edge(self) -> float | None:
        """v4: a decided verdict within knife_edge * z * the sd's relative error of a boundary is flagged."""
        return self.test.get("knife_edge")

    @property
    def looks(self) -> int:
        """Looks per claim at equal shares of its runs (O'Brien-Fleming repeated intervals)."""
        return int(self.test.get("looks", 1))

    def family_size(self, family: str) -> int:
        """The family's count of tests (Bonferroni's m): its testable claims ("always" too, v3) and trends."""
        return sum(c.family == family and c.testable for c in self.claims) + sum(
            t.family == family for t in self.trends
        )


def seed_of(sha256: str) -> int:
    """The root seed a plan fixes: the first 63 bits of its file's sha256."""
    return int(sha256[:16], 16) >> 1


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_toml(path: Path) -> tuple[bytes, dict]:
    """A plan file's bytes (what its sha256 is of) and its TOML document; ValueError naming the
    file when it cannot be read or is not TOML."""
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise ValueError(f"plan {path} cannot be read ({e.strerror or e})") from None
    try:
        return raw, tomllib.loads(raw.decode())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"plan {path} is not valid TOML ({e})") from None


def load(path: Path = PLAN) -> Plan:
    """The plan at ``path``; ValueError naming the first problem."""
    path = Path(path)
    raw, doc = read_toml(path)
    for section in ("test", "rule", "best", "families", "calibration"):
        if not isinstance(doc.get(section), dict):
            raise ValueError(f"plan {path}: missing section [{section}]")
    _values(doc, path)
    claims = tuple(_make(Claim, c, path) for c in doc.get("claim", []))
    trends = tuple(_make(Trend, t, path) for t in doc.get("trend", []))
    ids = [x.id for x in (*claims, *trends)]
    if len(set(ids)) != len(ids):
        raise ValueError(f"plan {path}: claim ids repeat")
    from bqlmj import methods, tasks

    for f in doc["calibration"].get("fit", []):
        name = f.get("name", "?") if isinstance(f, dict) else "?"
        ok = isinstance(f, dict) and f.get("task") in tasks.names() and isinstance(f.get("rows"), list)
        _check(ok, path, f"calibration fit {name!r}", f"its task must be one of {', '.join(tasks.names())}")
        for m in f["rows"]:
            _check(m in methods.names(), path, f"calibration fit {name!r}", f"row {m!r} is not one of bqlmj's methods")
    for c in claims:
        _check(c.task in tasks.names(), path, c.id, f"task {c.task!r} is not one of {', '.join(tasks.names())}")
        for m in (c.a, c.b):
            _check(m in methods.names(), path, c.id, f"method {m!r} is not one of bqlmj's")
        for name in ("paper_a", "paper_b", "paper_sd_a", "paper_sd_b"):
            v = getattr(c, name)
            ok = (
                isinstance(v, (int, float))
                and not isinstance(v, bool)
                and (math.isfinite(v) or name.startswith("paper_sd"))
            )
            _check(ok, path, c.id, f"{name} must be a number, got {v!r}")
        _check(c.family in doc["families"], path, c.id, f"family {c.family!r} is not declared")
        _check(c.direction in DIRECTIONS and c.kind in KINDS, path, c.id, "bad direction or kind")
        _check(c.metric in doc["best"], path, c.id, f"metric {c.metric!r} has no [best] value")
        _check(isinstance(c.runs, int) and c.runs >= 3, path, c.id, "runs must be an integer >= 3")
        _check(c.testable or bool(c.reason), path, c.id, "a claim declared not testable needs its reason")
    for t in trends:
        _check(t.family in doc["families"], path, t.id, f"family {t.family!r} is not declared")
        _check(t.axis in ("alpha_b", "gamma_b") and t.better in ("smaller", "bigger"), path, t.id, "bad axis")
        _check(isinstance(t.runs, int) and t.runs >= 3, path, t.id, "runs must be an integer >= 3")
    return Plan(path, hashlib.sha256(raw).hexdigest(), doc, claims, trends)


# [section] key -> (what it must be, test): checked before any run, so that a bad value fails in a
# line, not as a traceback after hours of runs.
def _number(lo, hi, integer=False, closed=(False, False)):
    def ok(v):
        if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)) or not math.isfinite(v):
            return False
        return (lo <= v if closed[0] else lo < v) and (v <= hi if closed[1] else v < hi)

    return ok


def check_numbers(table: dict, bounds, need) -> None:
    """Each (key, lo, hi, integer, closed) of ``bounds`` against ``table`` (a study's [test]):
    need(False, message) for the first value that is missing or outside its interval."""
    for key, lo, hi, integer, closed in bounds:
        v = table.get(key)
        what = f"{'a whole number' if integer else 'a number'} in {'(['[closed[0]]}{lo}, {hi}{')]'[closed[1]]}"
        need(_number(lo, hi, integer, closed)(v), f"[test] {key} must be {what}, got {v!r}")


SCHEMA = {
    ("test", "alpha"): ("a number in (0, 1)", _number(0, 1)),
    ("test", "n_boot"): ("a whole number >= 100", _number(100, math.inf, True, (True, False))),
    ("test", "power"): ("a number in (0, 1)", _number(0, 1)),
    ("test", "safety"): ("a number >= 1", _number(1, math.inf, closed=(True, False))),
    ("test", "budget_minutes"): ("a positive number", _number(0, math.inf)),
    ("test", "exploratory_seed"): ("a whole number >= 0", _number(0, 2**63, True, (True, False))),
    ("rule", "margin"): ("a number in (0, 1)", _number(0, 1)),
    ("rule", "trend_margin"): ("a number in (0, 1)", _number(0, 1)),
    ("rule", "at_bound"): ("a number in (0, 1]", _number(0, 1, closed=(False, True))),
}
OPTIONAL = {
    ("test", "looks"): ("a whole number in 1..10", _number(1, 10, True, (True, True))),
    ("test", "precision"): ("a positive number", _number(0, math.inf)),
    ("test", "mujoco_budget_cpu_hours"): ("a positive number", _number(0, math.inf)),
    ("test", "sd"): ('"delta" or "bootstrap"', lambda v: v in ("delta", "bootstrap")),  # v4: "delta"
    ("test", "knife_edge"): ("a positive number", _number(0, math.inf)),  # v4
    ("rule", "change_margin"): ("a number in (0, 1]", _number(0, 1, closed=(False, True))),  # v4
}


def _values(doc: dict, path: Path) -> None:
    """ValueError naming the first value of [test], [rule], [best] or [bounds] that is missing or
    out of its range, or a primary physics that bqlmj has not."""
    from bqlmj.physics import PHYSICS

    for (section, name), (what, ok) in {**SCHEMA, **OPTIONAL}.items():
        if name not in doc[section]:
            if (section, name) in SCHEMA:
                raise ValueError(f"plan {path}: [{section}] {name} is missing ({what})")
            continue
        if not ok(doc[section][name]):
            raise ValueError(f"plan {path}: [{section}] {name} must be {what}, got {doc[section][name]!r}")
    for section in ("best", "bounds"):
        for name, v in doc.get(section, {}).items():
            values = v if isinstance(v, list) else [v]
            if not all(_number(-math.inf, math.inf)(x) for x in values) or not values:
                raise ValueError(f"plan {path}: [{section}] {name} must be finite numbers, got {v!r}")
    cost = doc["test"].get("mujoco_cost", {})
    if not isinstance(cost, dict) or not all(_number(0, math.inf)(v) for v in cost.values()):
        raise ValueError(f"plan {path}: [test] mujoco_cost must map tasks to positive numbers, got {cost!r}")
    physics = doc.get("physics", "equations")
    for p in [physics] if isinstance(physics, str) else physics:
        if p not in PHYSICS:
            raise ValueError(f"plan {path}: physics {p!r} is not one of {', '.join(PHYSICS)}")


def _make(cls, entry: dict, path: Path):
    names = set(cls.__dataclass_fields__)
    unknown = set(entry) - names
    if unknown:
        raise ValueError(f"plan {path}: {entry.get('id', '?')}: unknown key(s) {', '.join(sorted(unknown))}")
    try:
        return cls(**entry)
    except TypeError as e:
        raise ValueError(f"plan {path}: {entry.get('id', '?')}: {e}") from None


def _check(ok: bool, path: Path, cid: str, message: str) -> None:
    if not ok:
        raise ValueError(f"plan {path}: {cid}: {message}")


def frozen_in(path: Path) -> str | None:
    """The commit that froze ``path`` as it is now: the oldest of the unbroken run of commits, newest
    first and following copies and renames (an archived plan names the commit that froze it), whose
    copy is byte-equal to the file. None when the file is uncommitted, edited since, or not in a git
    checkout."""
    path = Path(path).resolve()
    try:
        top = subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], cwd=path.parent, capture_output=True, text=True, check=True
        ).stdout.strip()
        rel = path.relative_to(Path(top).resolve()).as_posix()
        log = subprocess.run(
            ["git", "log", "--follow", "--format=%x00%H", "--name-only", "--", rel],
            cwd=top,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        now, found = path.read_bytes(), None
        for entry in log.split("\0")[1:]:
            commit, *names = entry.split()
            blob = subprocess.run(["git", "show", f"{commit}:{names[-1]}"], cwd=top, capture_output=True).stdout
            if blob != now:
                break
            found = commit
    except (OSError, subprocess.CalledProcessError, ValueError, IndexError):
        return None
    return found
