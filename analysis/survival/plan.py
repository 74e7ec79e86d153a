"""The campaign's plan (``survival.toml``): its rows (a claim and a change of physics), test and runs
per row, read and checked."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from analysis.plan import Claim, Frozen, Plan, check_numbers, read_toml
from analysis.plan import load as load_plan
from analysis.stats.confirmatory import obf_bounds
from bqlmj import tasks
from bqlmj.physics import engine


HERE = Path(__file__).parents[1]  # analysis/
PLAN = HERE / "survival.toml"
OUT = HERE / "report" / "survival"
MUJOCO = "mujoco-native"  # a physics row's change: the equations to MuJoCo's own mj_step
SMOKE = "smoke"  # the verdict of every row of a --quick run: too few runs to be evidence
QUICK = {"runs": 3, "looks": 2, "rows": 2}  # what --quick runs: the first physics row and the first variant cell
STOPS = ("unchanged", "weakened", "vanished", "reversed", "strengthened")  # a row decided: no more runs


class Row(NamedTuple):
    """One question of the campaign: ``claim`` on its base physics and under ``change`` (``MUJOCO``:
    the equations to mujoco-native; else a variant's name, on mujoco-native)."""

    claim: Claim
    change: str

    @property
    def physics_row(self) -> bool:
        return self.change == MUJOCO

    @property
    def id(self) -> str:
        return f"{self.claim.id} @ {self.change}"

    @property
    def family(self) -> str:
        return f"{self.claim.task} physics" if self.physics_row else f"{self.claim.task} {self.change}"

    def side(self, changed: bool) -> tuple[str, str]:
        """(physics, variant) of the base's side or the changed one."""
        if self.physics_row:
            return (MUJOCO if changed else "equations"), ""
        return MUJOCO, (self.change if changed else "")


@dataclass(frozen=True)
class Survival(Frozen):
    """The campaign of ``analysis/survival.toml``: its rows in their order, test and runs per row."""

    base: Plan  # plan v4: the claims, seed, preset and rule
    rows: tuple[Row, ...]
    runs: dict  # row id -> runs per arm at the last look (empty before --design)

    def folder(self, physics: str) -> Path:
        """Plan v4's confirmatory run on ``physics``, whose journal the campaign borrows."""
        return self.path.parent / self.doc["mujoco" if engine(physics).mujoco else "equations"]

    def m(self, family: str) -> int:
        return sum(r.family == family for r in self.rows)

    def z(self, row: Row, look: int, looks: int) -> float:
        return obf_bounds(self.test["alpha"] / self.m(row.family), looks)[look - 1]


def load(path: Path = PLAN) -> Survival:
    """The campaign's plan at ``path``; ValueError naming the first problem."""
    path = Path(path)
    raw, doc = read_toml(path)

    def need(ok, what: str) -> None:
        if not ok:
            raise ValueError(f"plan {path}: {what}")

    shapes = {
        "base_plan": str,
        "base_plan_sha256": str,
        "equations": str,
        "mujoco": str,
        "physics_rows": list,
        "variant_claims": dict,
        "variants": dict,
        "test": dict,
    }
    for key, kind in shapes.items():
        need(isinstance(doc.get(key), kind), f"{key} must be a {kind.__name__}, got {doc.get(key)!r}")
    base = load_plan(path.parent / doc["base_plan"])
    need(
        base.sha256 == doc["base_plan_sha256"],
        f"{doc['base_plan']} is not the plan of sha256 {doc['base_plan_sha256'][:16]}",
    )
    need("change_margin" in base.rule, f"{doc['base_plan']} has no change_margin: plan v4's rule decides here")
    by_id = {c.id: c for c in base.claims}

    def claim(cid) -> Claim:
        c = by_id.get(cid)
        need(
            c is not None and c.kind == "shift" and c.testable,
            f"{cid!r} is not a testable shift claim of the base plan",
        )
        return c

    rows = [Row(claim(cid), MUJOCO) for cid in doc["physics_rows"]]
    need(all(r.claim.task != "cliffwalk" for r in rows), "the cliff walk has no physics to change")
    for task, vs in doc["variants"].items():
        need(task in tasks.names(), f"[variants] {task} is not a task")
        need(isinstance(vs, list) and vs, f"[variants] {task} must be an array of variant names")
        for v in vs:
            need(v in tasks.get(task).physics.variants, f"[variants] the {task} has no variant {v!r}")
        cids = doc["variant_claims"].get(task)
        need(isinstance(cids, list) and cids, f"variant_claims has no array of claims for the {task}")
        mine = [claim(cid) for cid in cids]
        need(all(c.task == task for c in mine), f"variant_claims.{task} holds another task's claim")
        rows += [Row(c, v) for v in vs for c in mine]
    need(rows, "no rows")
    test = doc["test"]
    above, both = (False, True), (True, True)  # every real number strictly above its lower bound
    check_numbers(
        test,
        (
            ("alpha", 0, 1, False, above),
            ("power", 0, 1, False, above),
            ("looks", 1, 10, True, both),
            ("max_runs", 3, 100_000, True, both),
            ("budget_cpu_hours", 0, 10_000, False, above),
            ("pilot_runs", 1, 100, True, both),
            ("pilot_seed", 0, 2**63, True, both),
        ),
        need,
    )
    runs = doc.get("runs", {})
    need(isinstance(runs, dict), "[runs] must be a table")
    ids = {r.id for r in rows}
    flat = {}
    for cid, per in runs.items():
        need(isinstance(per, dict), f"[runs] {cid} must map each change to runs per arm")
        for change, n in per.items():
            rid = f"{cid} @ {change}"
            need(rid in ids, f"[runs] {rid} is not one of the plan's rows")
            need(
                isinstance(n, int) and 3 <= n <= test["max_runs"],
                f"[runs] {rid}: runs must be in 3..{test['max_runs']}",
            )
            flat[rid] = n
    return Survival(path, hashlib.sha256(raw).hexdigest(), doc, base, tuple(rows), flat)
