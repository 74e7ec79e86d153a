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
class Plan:
    path: Path
    sha256: str
    doc: dict
    claims: tuple[Claim, ...]
    trends: tuple[Trend, ...]

    @property
    def seed(self) -> int:
        return seed_of(self.sha256)

    @property
    def test(self) -> dict:
        return self.doc["test"]

    @property
    def rule(self) -> dict:
        return self.doc["rule"]

    @property
    def best(self) -> dict:
        return self.doc["best"]

    @property
    def families(self) -> dict:
        return self.doc["families"]

    def family_size(self, family: str) -> int:
        """The family's count of tests (Bonferroni's m): its testable shift claims and trends."""
        return sum(c.family == family and c.testable and c.kind == "shift" for c in self.claims) + sum(
            t.family == family for t in self.trends
        )

    def frozen_in(self) -> str | None:
        return frozen_in(self.path)


def seed_of(sha256: str) -> int:
    """The root seed a plan fixes: the first 63 bits of its file's sha256."""
    return int(sha256[:16], 16) >> 1


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load(path: Path = PLAN) -> Plan:
    """The plan at ``path``; ValueError naming the first problem."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ValueError(f"plan {path} cannot be read ({e.strerror or e})") from None
    try:
        doc = tomllib.loads(raw.decode())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"plan {path} is not valid TOML ({e})") from None
    for section in ("test", "rule", "best", "families", "calibration"):
        if not isinstance(doc.get(section), dict):
            raise ValueError(f"plan {path}: missing section [{section}]")
    claims = tuple(_make(Claim, c, path) for c in doc.get("claim", []))
    trends = tuple(_make(Trend, t, path) for t in doc.get("trend", []))
    ids = [x.id for x in (*claims, *trends)]
    if len(set(ids)) != len(ids):
        raise ValueError(f"plan {path}: claim ids repeat")
    for c in claims:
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
    """The newest commit whose copy of ``path`` is byte-equal to the file now (None when the
    file is uncommitted, edited since, or not in a git checkout)."""
    path = Path(path).resolve()
    try:
        top = subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], cwd=path.parent, capture_output=True, text=True, check=True
        ).stdout.strip()
        rel = path.relative_to(Path(top).resolve()).as_posix()
        log = subprocess.run(
            ["git", "log", "--format=%H", "--", rel], cwd=top, capture_output=True, text=True, check=True
        ).stdout.split()
        if not log:
            return None
        blob = subprocess.run(["git", "show", f"{log[0]}:{rel}"], cwd=top, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError, ValueError):
        return None
    return log[0] if blob == path.read_bytes() else None
