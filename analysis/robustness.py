"""Do the backward-Q claims survive MuJoCo's physics variants? ``python -m analysis.robustness``.

Runs the variant study that ``analysis/robustness.toml`` fixes: each of its claims (plan v3's,
``analysis/plan.toml``) on each of its task's variants (``bqlmj.variants``), under
``mujoco-native`` and plan v3's preset, on plan v3's seed, so that run k of a variant pairs with
run k of the base, plan v3's confirmatory run on ``mujoco-native`` (``analysis/report/mujoco-native/``,
whose journal is read and never written). The question per cell is the change
Delta e = e_variant - e_base (``stats.confirmatory.change_effect``): unchanged, weakened, vanished,
reversed, strengthened or inconclusive, Bonferroni over a task's claims on a variant, with the
cell's power against "the base effect vanished" and its MDE, both from its own runs.

``--design`` sets the runs per cell before any run of the study: the base's spreads, a cost pilot
(a few runs of every cell on the exploratory seed, their times alone), and the allocator
(``allocate``) within the plan's budget; it writes ``design.json`` and the ``[runs]`` table for the
plan. Without it: the study at the plan's counts, journaled (``--resume``; the compact
``runs.jsonl.gz`` is committed), into ``robustness.md``, ``robustness.csv``, ``robustness.png``
and ``drift.csv`` (how far the finer integrations drift from the paper's Euler: ``analysis.drift``). ``--quick``: a
smoke test into scratch, every verdict ``smoke``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.drift import drift, drift_lines
from analysis.campaign import (
    Campaign,
    execution_arguments,
    guarded_main,
    plan_session_arguments,
    refused_unfrozen,
    stamped_store,
)
from analysis.store import Context, Store
from analysis.common import atomic, dump_json, flat_row, fmt, runs_table, shown, write_csv
from analysis.plan import Claim, Frozen, Plan, read_toml
from analysis.plan import load as load_plan
from analysis.stats.confirmatory import (
    CHANGE_VERDICTS,
    change_effect,
    change_mde,
    change_power,
    change_se,
    gap_effect,
    runs_for_change,
    z_of,
)
from bqlmj import tasks
from bqlmj.physics import PHYSICS, engine
from bqlmj.executor import RUN_FAULTS, Executor

HERE = Path(__file__).parent
# The study of plan v3's MuJoCo base (robustness plan v1), archived with that plan byte for byte in a
# tree that mirrors analysis/, so the paths inside its frozen files hold; a study under the current
# plan takes these defaults over when it is written.
PLAN = HERE / "archive" / "plan-v3" / "robustness.toml"
OUT = HERE / "archive" / "plan-v3" / "report" / "robustness"
SMOKE = "smoke"  # the verdict of every cell of a --quick run: too few runs to be evidence
QUICK = {"runs": 3, "claims": ("t4-bq-q-LE", "t6-bq-q-trials"), "variants": 1}  # what --quick runs


# --- the plan -----------------------------------------------------------------------------------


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
    test = doc["test"]
    for key, lo, hi, whole in (  # alpha, margin and power strictly inside (0, 1)
        ("alpha", 0, 1, False),
        ("margin", 0, 1, False),
        ("power", 0, 1, False),
        ("safety", 1, 100, False),
        ("budget_wall_hours", 0, 1000, False),
        ("workers", 1, 1024, True),
        ("pilot_runs", 1, 1000, True),
        ("n_boot", 100, 10**6, True),
    ):
        v = test.get(key)
        ok = isinstance(v, int if whole else (int, float)) and not isinstance(v, bool) and lo <= v <= hi
        if key in ("alpha", "margin", "power"):
            ok = ok and lo < v < hi
        need(ok, f"[test] {key} must be {'a whole number' if whole else 'a number'} in [{lo}, {hi}], got {v!r}")
    runs = doc.get("runs", {})
    for cid, per in runs.items():
        need(cid in doc["claims"] and isinstance(per, dict), f"[runs] {cid} is not one of the study's claims")
        c = by_id[cid]
        for v, n in per.items():
            need(v in variants[c.task], f"[runs] {cid}: {v!r} is not one of the {c.task}'s variants here")
            top = base_runs(base, c)
            need(isinstance(n, int) and 3 <= n <= top, f"[runs] {cid} {v}: runs must be in 3..{top} (the base's)")
    return Study(path, hashlib.sha256(raw).hexdigest(), doc, base, claims, variants, runs)


# --- the cells ------------------------------------------------------------------------------------


def context(study: Study, quick: bool = False, seed: int | None = None, workers: int = 1) -> Context:
    """Plan v3's context on the study's physics: its preset and (default) its seed, so that the cells
    are those of the base's journal and run k has the base's seed."""
    base = study.base_plan
    return Context(
        physics=study.doc["physics"],
        quick=quick,
        seed=base.seed if seed is None else seed,
        preset=base.doc["preset"],
        workers=workers,
    )


def arms(ctx: Context, c: Claim, variant: str, n: int) -> tuple[tuple, tuple]:
    """The claim's two cells (A, B) on ``variant`` ("": the base) at n runs."""
    v = {"variant": variant} if variant else {}
    return ctx.cell(c.task, c.a, runs=n, **c.a_over, **v), ctx.cell(c.task, c.b, runs=n, **c.b_over, **v)


def selected(study: Study, quick: bool) -> list[tuple[Claim, str]]:
    """The cells a session runs: every designed cell, or --quick's few."""
    if not quick:
        return study.cells()
    first = {t: vs[: QUICK["variants"]] for t, vs in study.variants.items()}
    return [(c, v) for c, v in study.cells() if c.id in QUICK["claims"] and v in first[c.task]]


def base_runs(base: Plan, c: Claim) -> int:
    """The base's runs per arm of a claim: plan v3's count of its two cells, the most that any of
    plan v3's claims on those cells draws (a task's claims on LE, TLE and success share them)."""
    same = (c.task, c.a, c.b, tuple(sorted(c.a_over.items())), tuple(sorted(c.b_over.items())))
    return max(
        x.runs
        for x in base.claims
        if (x.task, x.a, x.b, tuple(sorted(x.a_over.items())), tuple(sorted(x.b_over.items()))) == same
    )


def counts(study: Study, c: Claim, v: str, quick: bool) -> tuple[int, int]:
    """Runs per arm of the base (``base_runs``) and of the variant (the plan's [runs])."""
    if quick:
        return QUICK["runs"], QUICK["runs"]
    return base_runs(study.base_plan, c), study.runs[c.id][v]


def needed(study: Study, ctx: Context, quick: bool) -> list[tuple]:
    out = []
    for c, v in selected(study, quick):
        n0, n1 = counts(study, c, v, quick)
        out += [*arms(ctx, c, "", n0), *arms(ctx, c, v, n1)]
    return out


def base_store(study: Study, ctx: Context) -> Store:
    """The base's runs, from its folder's compact journal (read only); ValueError when the folder holds
    no journal of the base plan (a missing or mistyped base is never read as "no runs yet")."""
    folder, sha = study.base_dir, study.base_plan.sha256
    stamp = folder / "plan.sha256"
    if not (folder / "runs.jsonl.gz").is_file():
        raise ValueError(f"{folder} holds no compact journal (runs.jsonl.gz) of the base's runs")
    if not stamp.is_file() or stamp.read_text().strip() != sha:
        raise ValueError(f"{folder} holds no run of the base plan (sha256 {sha[:16]})")
    store = Store.read_only(ctx, folder)
    if not store.results:
        raise ValueError(f"{folder}/runs.jsonl.gz holds no run")
    return store


# --- the decision ---------------------------------------------------------------------------------


def decide(study: Study, ctx: Context, store: Store, quick: bool = False) -> list[dict]:
    """One row per cell (claim x variant): e on the base and on the variant, Delta e, the verdict,
    the cell's own power and MDE."""
    base, test = study.base_plan, study.test
    rows = []
    for c, v in selected(study, quick):
        n0, n1 = counts(study, c, v, quick)
        (a0, b0), (a1, b1) = arms(ctx, c, "", n0), arms(ctx, c, v, n1)
        r = change_effect(
            store.metric(a0, c.metric),
            store.metric(b0, c.metric),
            store.metric(a1, c.metric),
            store.metric(b1, c.metric),
            base.best[c.metric],
            study.z(c.task),
            test["margin"],
            test["power"],
            test["n_boot"],
            bounds=tuple(base.doc["bounds"].get(c.metric, ())),
        )
        secs = [x.get("time_s", 0.0) for cell in (a1, b1) for x in store.rows(cell)]
        rows.append(
            {
                "id": c.id,
                "task": c.task,
                "claim": c.text(),
                "variant": v,
                "m": study.m(c.task),
                **r,
                "verdict": SMOKE if quick else r["verdict"],
                "seconds_per_run": float(np.mean(secs)) if secs else math.nan,
            }
        )
    return rows


# --- the design -----------------------------------------------------------------------------------


def allocate(cells: list[dict], budget: float) -> dict:
    """Runs per arm on each variant for every cell within ``budget`` CPU-seconds.

    A cell (a dict) names its ``variant``, its two ``arms`` and their ``cost`` (seconds per run),
    ``need`` (the runs per arm for the target power; inf when no count up to ``n_max`` reaches it),
    ``n_max`` (the base's runs: a variant run pairs with the base run of its index), and the design's
    sd inputs (``sd_a``, ``sd_b``, ``gap_b``, ``e_base``, ``n_base``, ``z``, ``power``). Arms that
    several cells share (a task's claims on two metrics) are run once, at the most runs any asks.

    First the cells whose need fits, cheapest first, each at its need; then the rest share what is
    left at one common cap (the largest that fits). Every cell gets at least 3 runs per arm, and
    reads all the runs its arms get for other cells. A cell
    below its need is cut; every cell states its design power
    and MDE at the runs it gets, and its ``limit``: "budget" (fewer runs than it needs), "base" (no
    count up to ``n_max`` reaches the power: the base's own runs leave too wide an interval), or ""."""
    got: dict[tuple, int] = {}

    def extra(cell: dict, n: int, have: dict) -> float:
        return sum(max(0, n - have.get((cell["variant"], a), 0)) * s for a, s in zip(cell["arms"], cell["cost"]))

    def give(cell: dict, n: int, have: dict) -> None:
        for a in cell["arms"]:
            have[(cell["variant"], a)] = max(n, have.get((cell["variant"], a), 0))

    spent, runs, pending = 0.0, {}, [c for c in cells if math.isfinite(c["need"])]
    while pending:
        cell = min(pending, key=lambda c: extra(c, min(c["need"], c["n_max"]), got))
        n = int(min(cell["need"], cell["n_max"]))
        cost = extra(cell, n, got)
        if spent + cost > budget:
            break
        spent += cost
        give(cell, n, got)
        runs[(cell["id"], cell["variant"])] = n
        pending.remove(cell)
    rest = [c for c in cells if (c["id"], c["variant"]) not in runs]

    def at_cap(cap: int) -> tuple[float, dict, dict]:
        have, out = dict(got), {}
        total = spent
        for c in rest:
            mine = min(have.get((c["variant"], a), 0) for a in c["arms"])
            n = int(min(c["n_max"], max(cap, mine, 3)))
            total += extra(c, n, have)
            give(c, n, have)
            out[(c["id"], c["variant"])] = n
        return total, out, have

    lo, hi = 3, max([c["n_max"] for c in rest], default=3)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if at_cap(mid)[0] <= budget else (lo, mid - 1)
    total, capped, have = at_cap(lo)
    runs.update(capped)
    out = []
    for c in cells:  # a cell reads every run its arms get for another cell: they cost nothing more
        n = int(min(c["n_max"], max(runs[(c["id"], c["variant"])], min(have[(c["variant"], a)] for a in c["arms"]))))
        se = change_se(c["sd_a"], c["sd_b"], c["gap_b"], c["e_base"], n, c["n_base"])
        out.append(
            {
                "id": c["id"],
                "variant": c["variant"],
                "runs": n,
                "need": c["need"],
                "limit": "budget" if n < min(c["need"], c["n_max"]) else "base" if c["need"] > c["n_max"] else "",
                "power": change_power(c["e_base"], se, c["z"]),
                "mde": change_mde(se, c["z"], c["power"]),
            }
        )
    return {"cells": out, "cpu_seconds": total, "budget_cpu_seconds": budget, "fits": total <= budget}


def pilot_factors(study: Study, store: Store, ctx: Context) -> dict:
    """(task, variant) -> a variant run's cost over a base run's: summed times of the pilot's runs
    of the same arms and run indices."""
    n = study.test["pilot_runs"]
    out = {}
    for task, vs in study.variants.items():
        mine = [c for c in study.claims if c.task == task]

        def seconds(v):
            return sum(x["time_s"] for c in mine for cell in arms(ctx, c, v, n) for x in store.rows(cell))

        base = seconds("")
        out.update({(task, v): seconds(v) / base for v in vs})
    return out


def pilot_cells(study: Study, ctx: Context) -> list[tuple]:
    n = study.test["pilot_runs"]
    return [x for c in study.claims for v in ("", *study.variants[c.task]) for x in arms(ctx, c, v, n)]


def design(study: Study, base: Store, factors: dict, ctx: Context) -> dict:
    """The design from the base's drawn runs (spreads, e, seconds per run) and the pilot's cost
    factors: the base's missing runs up to plan v3's counts first, then ``allocate`` within the
    rest of the budget."""
    test = study.test
    budget = test["budget_wall_hours"] * 3600 * test["workers"]
    target: dict[tuple, int] = {}  # base cell -> its runs
    spread, cells = {}, []
    for c in study.claims:
        a, b = arms(ctx, c, "", base_runs(study.base_plan, c))
        n = min(base.drawn(a), base.drawn(b))
        xa, xb = (np.array([base.results[cell[:4], k][c.metric] for k in range(n)], float) for cell in (a, b))
        best = study.base_plan.best[c.metric]
        secs = {cell[:4]: float(np.mean([base.results[cell[:4], k]["time_s"] for k in range(n)])) for cell in (a, b)}
        spread[c.id] = {
            "n_drawn": n,
            "sd_a": float(np.std(xa, ddof=1)),
            "sd_b": float(np.std(xb, ddof=1)),
            "gap_b": float(xb.mean() - best),
            "e_base": gap_effect(xa, xb, best),
            "seconds": secs,
        }
        for cell in (a, b):
            target[cell[:4]] = max(target.get(cell[:4], 0), base_runs(study.base_plan, c))
    base_cost = 0.0
    for cell, want in target.items():
        have = base.drawn(cell)
        mean = next(s["seconds"][cell] for s in spread.values() if cell in s["seconds"])
        base_cost += max(0, want - have) * mean
    for c, v in study.cells():
        s, z = spread[c.id], study.z(c.task)
        a, b = (cell[:4] for cell in arms(ctx, c, "", 0))
        n0 = base_runs(study.base_plan, c)
        need = runs_for_change(s["e_base"], s["sd_a"], s["sd_b"], s["gap_b"], n0, z, test["power"])
        cells.append(
            {
                "id": c.id,
                "variant": v,
                "arms": (a, b),
                "cost": tuple(s["seconds"][x] * factors[(c.task, v)] for x in (a, b)),
                "need": math.ceil(need * test["safety"]) if math.isfinite(need) else math.inf,
                "n_max": n0,
                "n_base": n0,
                "z": z,
                "power": test["power"],
                **{k: s[k] for k in ("sd_a", "sd_b", "gap_b", "e_base")},
            }
        )
    alloc = allocate(cells, budget - base_cost)
    return {
        "budget_cpu_seconds": budget,
        "base_cpu_seconds": base_cost,
        "variant_cpu_seconds": alloc["cpu_seconds"],
        "fits": alloc["fits"],
        "factors": {f"{t} {v}": f for (t, v), f in factors.items()},
        "spread": {i: {k: x for k, x in s.items() if k != "seconds"} for i, s in spread.items()},
        "cells": alloc["cells"],
    }


# --- the report -----------------------------------------------------------------------------------

CODE = {
    "unchanged": "=",
    "weakened": "-",
    "vanished": "0",
    "reversed": "R",
    "strengthened": "+",
    "inconclusive": "?",
    "not testable here": "T",
    SMOKE: "S",
}


def csv_row(r: dict) -> dict:
    """A cell's row for robustness.csv: the runs per arm as base_runs_a, _b and variant_runs_a, _b."""
    n = r["n"]
    rest = {k: v for k, v in r.items() if k != "n"}
    return flat_row({"id": r["id"], "variant": r["variant"], "base_runs": n[:2], "variant_runs": n[2:], **rest})


def preset_sha256(name: str) -> str:
    from bqlmj.config import preset_path

    return hashlib.sha256(preset_path(name).read_bytes()).hexdigest()


def limit_of(r: dict, design: dict, margin: float) -> str:
    """What limits a cell, from the design (``design.json``'s cell: its runs, need and limit) and
    its base effect: the budget's cut, the base's own runs, a base effect inside the margin."""
    d = design.get((r["id"], r["variant"]))
    words = []
    if d is not None and d["limit"] == "budget":
        words.append(f"budget: {d['runs']} of the {fmt(d['need'])} runs it needs")
    elif d is not None and d["limit"] == "base":
        words.append("the base's runs: no count reaches the power")
    if np.isfinite(r["e_base"]) and r["e_base"] < margin:
        words.append(f"base e {fmt(r['e_base'], 2)} inside ±{margin}: unchanged cannot exclude vanished")
    return "; ".join(words) or "–"


def cell_lines(rows: list[dict], study: Study, design: dict) -> list[str]:
    lines = [
        "| claim | variant | runs base, variant (A; B) | e base [interval] | e variant [interval] | "
        "Delta e [interval] | verdict | power | MDE | limit |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        n = r["n"]
        lines.append(
            f"| {r['id']} | {r['variant']} | {n[0]}, {n[2]}; {n[1]}, {n[3]} | {fmt(r['e_base'], 3)} "
            f"[{fmt(r['base_ci'][0], 3)}, {fmt(r['base_ci'][1], 3)}] | {fmt(r['e_changed'], 3)} "
            f"[{fmt(r['changed_ci'][0], 3)}, {fmt(r['changed_ci'][1], 3)}] | {fmt(r['delta'], 3)} "
            f"[{fmt(r['ci'][0], 3)}, {fmt(r['ci'][1], 3)}] | **{r['verdict']}** | {fmt(r['power'], 2)} | "
            f"{fmt(r['mde'], 3)} | {limit_of(r, design, study.test['margin'])} |"
        )
    return lines


def caveat_lines(rows: list[dict], study: Study, design: dict) -> list[str]:
    """What this study's rule cannot tell, counted from its own cells."""
    margin = study.test["margin"]
    small = [r for r in rows if np.isfinite(r["e_base"]) and 0 < r["e_base"] < margin]
    blind = [r for r in small if r["verdict"] == "unchanged" and r["ci"][0] <= -r["e_base"]]
    cut = [r for r in rows if design.get((r["id"], r["variant"]), {}).get("limit") == "budget"]
    runs = sorted({design[(r["id"], r["variant"])]["runs"] for r in cut})
    return [
        "## What this rule cannot tell\n",
        f"- **Unchanged is an absolute margin** (|Delta e| < {margin}), but {len({r['id'] for r in small})} of the "
        f"{len({r['id'] for r in rows})} claims have a base effect below it ({len(small)} cells): there an effect "
        f"that vanished (Delta e = -e_base) can still read unchanged. {len(blind)} of the unchanged intervals "
        "hold the whole loss of the effect. Plan v4's rule takes a margin relative to the base effect instead.",
        "- **The power printed** is Pr(Delta e's upper limit < 0) if the effect vanished, Phi(e_base / sd - z): "
        "the chance of seeing a loss, not of the verdict 'vanished', which also asks the variant's e inside the "
        "margin.",
        f"- **The budget cut {len(cut)} cells** to {', '.join(map(str, runs)) or '–'} runs per arm (the "
        "`limit` column; `design.json` has each cell's need): their power and MDE are those of the runs they got.",
        "",
    ]


def matrix_lines(rows: list[dict], study: Study) -> list[str]:
    """Claims x variants at a glance: the verdict's code and Delta e."""
    out = []
    for task in dict.fromkeys(r["task"] for r in rows):
        vs = list(dict.fromkeys(r["variant"] for r in rows if r["task"] == task))
        out += [f"| {task} | " + " | ".join(vs) + " |", "|---|" + "---|" * len(vs)]
        for cid in dict.fromkeys(r["id"] for r in rows if r["task"] == task):
            got = {r["variant"]: r for r in rows if r["id"] == cid}
            out.append(
                f"| {cid} | "
                + " | ".join(f"**{CODE[got[v]['verdict']]}** {fmt(got[v]['delta'], 2)}" if v in got else "" for v in vs)
                + " |"
            )
        out.append("")
    return out


def figure(rows: list[dict], path: Path) -> None:
    """Per claim, e with its interval on the base and on each variant: a claim whose effect survives
    keeps its bars above 0 and level with the base's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ids = list(dict.fromkeys(r["id"] for r in rows))
    cols = min(3, len(ids))
    nrow = -(-len(ids) // cols)
    fig, panels = plt.subplots(nrow, cols, figsize=(3.6 * cols, 2.9 * nrow), squeeze=False)
    for ax in panels.flat[len(ids) :]:
        ax.set_visible(False)
    for ax, cid in zip(panels.flat, ids):
        mine = [r for r in rows if r["id"] == cid]
        names = ["base", *(r["variant"] for r in mine)]
        e = [mine[0]["e_base"], *(r["e_changed"] for r in mine)]
        ci = [mine[0]["base_ci"], *(r["changed_ci"] for r in mine)]
        x = np.arange(len(names))
        for i, (ei, (lo, hi)) in enumerate(zip(e, ci)):
            colour = "black" if i == 0 else "C0" if mine[i - 1]["verdict"] in ("unchanged", SMOKE) else "C3"
            if np.isfinite(ei):
                ax.errorbar([i], [ei], yerr=[[ei - lo], [hi - ei]], fmt="o", ms=4, capsize=3, color=colour)
        ax.axhline(0.0, color="k", lw=0.6)
        if np.isfinite(e[0]):
            ax.axhline(e[0], color="0.6", lw=0.6, ls="--")
        ax.set_xticks(x, names, fontsize=7, rotation=25)
        ax.set_title(cid, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    for row in panels:
        row[0].set_ylabel("e (share of the gap closed)", fontsize=8)
    fig.suptitle("e on the base and on each variant [interval at 1 - 0.05/m]; red: not unchanged", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(
    study: Study, rows: list[dict], drifts: list[dict], made: dict, argv, frozen, quick: bool, design: dict
) -> str:
    """The study's page; ``design``: (claim, variant) -> its cell of ``design.json`` (empty without one)."""
    base = study.base_plan
    test = study.test
    decided = [r for r in rows if r["verdict"] not in ("inconclusive", "not testable here", SMOKE)]
    powered = [r for r in rows if np.isfinite(r["power"]) and r["power"] >= test["power"]]
    families = ", ".join(f"{t} {study.m(t)}" for t in study.variants)
    cut = sum(p["ended"] != "finished" for p in made["parts"])
    tally = {v: sum(r["verdict"] == v for r in rows) for v in CHANGE_VERDICTS if any(r["verdict"] == v for r in rows)}
    head = (
        f"**Smoke test (`--quick`)**: {QUICK['runs']} runs per arm, small budgets, a few cells; every verdict reads "
        f"`{SMOKE}`. Not evidence.\n"
        if quick
        else "**The variant study under its plan**: claims, variants, families, rule and runs per cell were "
        "committed before these runs.\n"
    )
    lines = [
        "# Do the backward-Q claims survive MuJoCo's physics variants?\n",
        head,
        f"Plan `{study.path.name}` sha256 `{study.sha256}`, "
        + (f"frozen in commit `{frozen}`." if frozen else "**not committed as it is** (not frozen).")
        + "  ",
        f"Base: plan v3 (`{base.path.name}` sha256 `{base.sha256[:16]}…`), its confirmatory run on "
        f"`{study.doc['physics']}` (`{shown(study.base_dir)}/`); preset `{base.doc['preset']}` "
        f"(sha256 `{preset_sha256(base.doc['preset'])[:16]}…`); seed {base.seed} (plan v3's): run k of every "
        "cell uses SeedSequence(seed, spawn_key=(k,)) on the base and on every variant, so they pair.  ",
        f"Command: `python -m analysis.robustness {' '.join(argv)}`  ",
        f"Runs made {made['parts'][0]['start']} to {made['parts'][-1]['end']}: {made['runs']} runs in "
        f"{made['wall_s']} s wall over {len(made['parts'])} part(s) ({cut} cut and resumed) on "
        f"{platform.machine()}, {os.cpu_count()} "
        f"cores, Python {platform.python_version()}; load average {', '.join(str(p['load']) for p in made['parts'])} "
        f"at the parts' ends; workers {', '.join(str(p['workers']) for p in made['parts'])}.\n",
        "## Verdicts\n",
        f"{len(rows)} cells (claim x variant): {tally}. Decided: {len(decided)}. Power >= {test['power']} "
        f'against "the base effect vanished": {len(powered)} of {len(rows)}.\n',
        "How to read: e is plan v3's effect, the share of the baseline's gap to the metric's best value that "
        "the backward-Q method closes. Delta e = e_variant - e_base, from one paired bootstrap (each arm's run "
        "indices drawn once for base and variant; the base's extra runs apart), every interval estimate ± z · "
        f"sd at 1 - {test['alpha']}/m, m the task's claims on a variant ({families}). "
        f"Verdicts (`stats.confirmatory.change_verdict`, in this order): reversed (Delta e < 0 shown, the "
        f"base's e > 0 shown, the variant's e < 0 shown); vanished (Delta e < 0 shown, the base's e > 0 shown, "
        f"the variant's inside ±{test['margin']} and not above 0); unchanged (Delta e inside ±{test['margin']}); "
        "weakened (Delta e < 0 shown); strengthened (Delta e > 0 shown); inconclusive. Power: Pr(Delta e's "
        "interval excludes 0 below) if the base effect vanished, Phi(e_base / sd - z), at this cell's own sd "
        f"of Delta e; MDE: the least |Delta e| detected with power {test['power']}, (z + z_power) · sd.\n",
        *matrix_lines(rows, study),
        "Codes: **=** unchanged, **-** weakened, **0** vanished, **R** reversed, **+** strengthened, **?** "
        "inconclusive, **T** not testable here.\n",
        "![e on the base and on each variant](robustness.png)\n",
        "## Every cell\n",
        *cell_lines(rows, study, design),
        "",
        "Variants: "
        + "; ".join(f"`{v}`: {tasks.get(t).physics.variants[v].title}" for t, vs in study.variants.items() for v in vs)
        + ".\n",
    ]
    lines += caveat_lines(rows, study, design)
    lines += drift_lines(drifts)
    return "\n".join(lines) + "\n"


# --- the command line -----------------------------------------------------------------------------


def main(argv=None) -> int:
    """The command line: 0 done, 2 for a bad input, 1 if a file cannot be written, 130 when
    interrupted (the journal keeps every finished run)."""
    return guarded_main("analysis.robustness", _main, argv)


def _main(argv) -> int:
    prog = "analysis.robustness"
    ap = argparse.ArgumentParser(prog=f"python -m {prog}", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--plan", type=Path, default=PLAN, help="the study's plan (default: analysis/archive/plan-v3/robustness.toml)"
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where the report goes (default: analysis/archive/plan-v3/report/robustness; "
        "--design: robustness-design/; --quick: robustness-quick/)",
    )
    ap.add_argument(
        "--design",
        action="store_true",
        help="set the runs per cell (the cost pilot and the allocator): design.json and the [runs] table",
    )
    ap.add_argument("--quick", action="store_true", help="a smoke test: a few cells and runs, into scratch")
    execution_arguments(ap, seed=False)  # plan v3's seed pairs the runs with the base's
    plan_session_arguments(ap)
    args = ap.parse_args(argv)
    try:
        study = load(args.plan)
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    if args.design and args.quick:
        print(f"{prog}: error: --design and --quick are two modes: run them one at a time", file=sys.stderr)
        return 2
    mode = "design" if args.design else "quick" if args.quick else "study"
    args.out = args.out or {"design": Path("robustness-design"), "quick": Path("robustness-quick")}.get(mode, OUT)
    if args.workers < 1:
        print(f"{prog}: error: --workers must be >= 1", file=sys.stderr)
        return 2
    frozen = study.frozen_in()
    if mode == "study":
        if (
            not study.runs
            or set(study.runs) != {c.id for c in study.claims}
            or any(set(study.runs[c.id]) != set(study.variants[c.task]) for c in study.claims)
        ):
            print(f"{prog}: error: {args.plan} has no [runs] for every cell: run --design first", file=sys.stderr)
            return 2
        if refused_unfrozen(args, frozen, prog):
            return 2
    made_by = study.sha256 if mode != "design" else f"pilot-seed-{study.test['pilot_seed']}"
    seed = study.test["pilot_seed"] if mode == "design" else None
    ctx = context(study, quick=mode == "quick", seed=seed, workers=args.workers)
    ctx.out = args.out
    store = stamped_store(args, ctx, made_by, prog)
    if store is None:
        return 2
    base = None
    if mode != "quick":
        try:
            base = base_store(study, context(study))
        except (OSError, ValueError) as e:
            print(f"{prog}: error: the base's journal in {study.base_dir}: {e}", file=sys.stderr)
            return 2
        if mode == "study":
            store.borrow(base)
    campaign = Campaign(args.out / "session.json", store, args.resume, args.workers)
    cells = pilot_cells(study, ctx) if mode == "design" else needed(study, ctx, mode == "quick")
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            store.ensure(cells, label=f"{mode} runs")
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        return campaign.stop(prog, e)
    made = campaign.end("finished")
    if mode == "design":
        d = design(study, base, pilot_factors(study, store, ctx), context(study))
        dump_json(args.out / "design.json", d)
        atomic(args.out / "runs.toml", runs_table(d) + "\n")
        cut = [c for c in d["cells"] if c["limit"] == "budget"]
        print(
            f"design: {args.out / 'design.json'}; [runs] in {args.out / 'runs.toml'}; {len(cut)} of "
            f"{len(d['cells'])} cells cut; {d['base_cpu_seconds'] + d['variant_cpu_seconds']:.0f} of "
            f"{d['budget_cpu_seconds']:.0f} CPU-s"
        )
        return 0
    rows = decide(study, ctx, store, mode == "quick")
    drifts = drift(mode == "quick")
    write_csv(args.out / "robustness.csv", [csv_row(r) for r in rows])
    write_csv(args.out / "drift.csv", drifts)
    figure(rows, args.out / "robustness.png")
    planned = json.loads((args.out / "design.json").read_text()) if (args.out / "design.json").is_file() else {}
    cells = {(c["id"], c["variant"]): c for c in planned.get("cells", [])}
    atomic(args.out / "robustness.md", report(study, rows, drifts, made, argv, frozen, mode == "quick", cells))
    print(f"report: {args.out / 'robustness.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
