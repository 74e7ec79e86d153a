"""The variant study's plan (``robustness.toml``): its claims, variants, test and runs per cell, read and checked."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from analysis.plan import Claim, Frozen, Plan, check_numbers, read_toml
from analysis.plan import load as load_plan
from analysis.stats.confirmatory import z_of
from bqlmj import tasks
from bqlmj.physics import PHYSICS, engine


HERE = Path(__file__).parents[1]  # analysis/
# The study of plan v3's MuJoCo base (robustness plan v1), archived with that plan byte for byte in a
# tree that mirrors analysis/, so the paths inside its frozen files hold; a study under the current
# plan takes these defaults over when it is written.
PLAN = HERE / "archive" / "plan-v3" / "robustness.toml"
OUT = HERE / "archive" / "plan-v3" / "report" / "robustness"
SMOKE = "smoke"  # the verdict of every cell of a --quick run: too few runs to be evidence
QUICK = {"runs": 3, "claims": ("t4-bq-q-LE", "t6-bq-q-trials"), "variants": 1}  # what --quick runs


@dataclass(frozen=True)
class Study(Frozen):
    """The variant study of ``analysis/robustness.toml``: its claims (plan v3's), variants per task,
    test, and runs per arm on each variant per claim (``runs[claim id][variant]``)."""

    base_plan: Plan
    claims: tuple[Claim, ...]
    variants: dict  # task -> (variant names)
    runs: dict  # claim id -> variant -> runs per arm (empty before --design)

    @property
    def base_dir(self) -> Path:
        return self.path.parent / self.doc["base"]

    def cells(self) -> list[tuple[Claim, str]]:
        """Every designed cell: (claim, variant)."""
        return [(c, v) for c in self.claims for v in self.variants[c.task]]

    def m(self, task: str) -> int:
        """The family's size: a task's claims on one variant."""
        return sum(c.task == task for c in self.claims)

    def z(self, task: str) -> float:
        return z_of(self.test["alpha"], self.m(task))


def load(path: Path = PLAN) -> Study:
    """The study at ``path``; ValueError naming the first problem."""
    path = Path(path)
    raw, doc = read_toml(path)

    def need(ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"plan {path}: {what}")

    for key in ("base_plan", "base_plan_sha256", "base", "claims", "variants", "test", "physics"):
        need(key in doc, f"{key} is missing")
    for key, kind, what in (
        ("base_plan", str, "a file name"),
        ("base_plan_sha256", str, "a sha256"),
        ("base", str, "a folder"),
        ("claims", list, "an array of claim ids"),
        ("variants", dict, "a table of task = [variant names]"),
        ("test", dict, "a table"),
        ("physics", str, "a MuJoCo physics"),
    ):
        need(isinstance(doc[key], kind), f"{key} must be {what}, got {doc[key]!r}")
    need(
        doc["physics"] in PHYSICS and engine(doc["physics"]).mujoco,
        f"physics must be mujoco or mujoco-native, got {doc['physics']!r}",
    )
    base = load_plan(path.parent / doc["base_plan"])
    need(
        base.sha256 == doc["base_plan_sha256"],
        f"{doc['base_plan']} is not the plan of sha256 {doc['base_plan_sha256'][:16]}",
    )
    by_id = {c.id: c for c in base.claims}
    for cid in doc["claims"]:
        need(cid in by_id and by_id[cid].kind == "shift", f"claim {cid!r} is not a shift claim of {doc['base_plan']}")
    claims = tuple(by_id[cid] for cid in doc["claims"])
    need(
        all(isinstance(vs, list) and all(isinstance(v, str) for v in vs) for vs in doc["variants"].values()),
        "[variants] must map each task to an array of variant names",
    )
    variants = {t: tuple(vs) for t, vs in doc["variants"].items()}
    for c in claims:
        need(c.task in variants, f"claim {c.id}: no variants for the {c.task}")
    for t, vs in variants.items():
        need(t in tasks.names(), f"[variants] {t} is not a task")
        for v in vs:
            need(v in tasks.get(t).physics.variants, f"[variants] the {t} has no variant {v!r}")
    inside, both = (False, False), (True, True)  # alpha, margin and power strictly inside (0, 1)
    check_numbers(
        doc["test"],
        (
            ("alpha", 0, 1, False, inside),
            ("margin", 0, 1, False, inside),
            ("power", 0, 1, False, inside),
            ("safety", 1, 100, False, both),
            ("budget_wall_hours", 0, 1000, False, both),
            ("workers", 1, 1024, True, both),
            ("pilot_runs", 1, 1000, True, both),
            ("n_boot", 100, 10**6, True, both),
        ),
        need,
    )
    runs = doc.get("runs", {})
    for cid, per in runs.items():
        need(cid in doc["claims"] and isinstance(per, dict), f"[runs] {cid} is not one of the study's claims")
        c = by_id[cid]
        for v, n in per.items():
            need(v in variants[c.task], f"[runs] {cid}: {v!r} is not one of the {c.task}'s variants here")
            top = base_runs(base, c)
            need(isinstance(n, int) and 3 <= n <= top, f"[runs] {cid} {v}: runs must be in 3..{top} (the base's)")
    return Study(path, hashlib.sha256(raw).hexdigest(), doc, base, claims, variants, runs)


def base_runs(base: Plan, c: Claim) -> int:
    """The base's runs per arm of a claim: plan v3's count of its two cells, the most that any of
    plan v3's claims on those cells draws (a task's claims on LE, TLE and success share them)."""
    same = (c.task, c.a, c.b, tuple(sorted(c.a_over.items())), tuple(sorted(c.b_over.items())))
    return max(
        x.runs
        for x in base.claims
        if (x.task, x.a, x.b, tuple(sorted(x.a_over.items())), tuple(sorted(x.b_over.items()))) == same
    )
