"""Where the physics matters: do the claims survive MuJoCo and its variants? ``python -m analysis.survival``.

Runs the campaign that ``analysis/survival.toml`` fixes, under plan v4's change rule
(``stats.confirmatory.relative_change``, margin ``change_margin`` x the base's e). A row is one of
plan v4's claims on a base physics and a changed one, run k of both on plan v4's seed (paired):

- a physics row: the equations (the base) against ``mujoco-native``, the cart-pole's claims;
- a variant cell: ``mujoco-native`` (the base) against one of ``bqlmj.variants`` on it.

The rows are sequential: ``looks`` equally spaced looks up to each row's runs per arm (the plan's
``[runs]``), O'Brien-Fleming z at alpha / m per family (a physics rows' family; a task's claims on
one variant); a row whose verdict is decided (unchanged, weakened, vanished, reversed,
strengthened) and not knife-edge at a look draws no more runs. Plan v4's confirmatory runs
(``report/``, ``report/mujoco-native/``) are borrowed, read and never written.

``--design`` sets the runs per row before any run of the campaign: a cost pilot (a few runs of every
arm on the exploratory seed, timed in thread CPU in this process, so that the machine's load cannot
skew them; steps per run from the paired pilot runs against the base's journal), each row's power
for both of its outcomes (the effect kept: "unchanged"; lost: "vanished" or "reversed") from the
base's spreads, and the plan's budget; it writes ``design.json`` and the ``[runs]`` table. Without
it: the campaign, journaled (``--resume``; the compact ``runs.jsonl.gz`` and ``session.json`` are
committed between sittings), into ``survival.md``, ``survival.csv`` and ``survival.png``.
``--quick``: a smoke test into scratch, every verdict ``smoke``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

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
    CHANGE_VERDICTS_V4,
    change_draws,
    change_intervals,
    change_powers,
    delta_sd,
    finite_sd,
    gap_effect,
    look_runs,
    obf_bounds,
    relative_change,
    relative_verdict,
)
from bqlmj import tasks
from bqlmj.physics import engine
from bqlmj.executor import RUN_FAULTS, Executor

HERE = Path(__file__).parent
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


# --- the plan -------------------------------------------------------------------------------------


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
    for key, lo, hi, whole in (
        ("alpha", 0, 1, False),
        ("power", 0, 1, False),
        ("looks", 1, 10, True),
        ("max_runs", 3, 100_000, True),
        ("budget_cpu_hours", 0, 10_000, False),
        ("pilot_runs", 1, 100, True),
        ("pilot_seed", 0, 2**63, True),
    ):
        v = test.get(key)
        ok = isinstance(v, int if whole else (int, float)) and not isinstance(v, bool) and lo <= v <= hi
        need(
            ok and (whole or lo < v),
            f"[test] {key} must be {'a whole number' if whole else 'a number'} in [{lo}, {hi}], got {v!r}",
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


# --- the rows' cells ------------------------------------------------------------------------------


def contexts(s: Survival, quick: bool = False, seed: int | None = None, workers: int = 1) -> dict[str, Context]:
    """Plan v4's context on each physics: its preset and (default) its seed."""
    seed = s.base.seed if seed is None else seed
    return {
        p: Context(physics=p, quick=quick, seed=seed, preset=s.base.doc["preset"], workers=workers)
        for p in ("equations", MUJOCO)
    }


def arms(ctxs: dict, row: Row, changed: bool, n: int) -> tuple[tuple, tuple]:
    """The row's two cells (A, B) on its base's side or the changed one, at n runs."""
    physics, variant = row.side(changed)
    v, c = ({"variant": variant} if variant else {}), row.claim
    ctx = ctxs[physics]
    return ctx.cell(c.task, c.a, runs=n, **c.a_over, **v), ctx.cell(c.task, c.b, runs=n, **c.b_over, **v)


def selected(s: Survival, quick: bool) -> list[Row]:
    """The rows a session runs: every row, or --quick's first physics row and first variant cell."""
    if not quick:
        return list(s.rows)
    return [next(r for r in s.rows if r.physics_row), next(r for r in s.rows if not r.physics_row)][: QUICK["rows"]]


def row_runs(s: Survival, row: Row, quick: bool) -> int:
    return QUICK["runs"] if quick else s.runs[row.id]


def looks_of(s: Survival, quick: bool) -> int:
    return QUICK["looks"] if quick else s.test["looks"]


# --- the decision ---------------------------------------------------------------------------------


def decide(s: Survival, ctxs: dict, store: Store, row: Row, n: int, look: int, looks: int) -> dict:
    """The row at n runs per arm on both sides, at look ``look`` of ``looks``: plan v4's change rule."""
    c, base = row.claim, s.base
    (a0, b0), (a1, b1) = arms(ctxs, row, False, n), arms(ctxs, row, True, n)
    r = relative_change(
        *(store.metric(x, c.metric) for x in (a0, b0, a1, b1)),
        base.best[c.metric],
        s.z(row, look, looks),
        base.rule["change_margin"],
        base.knife_edge,
        tuple(base.doc["bounds"].get(c.metric, ())),
        base.rule["at_bound"],
    )
    return {"id": c.id, "variant": row.change, "task": c.task, "claim": c.text(), "family": row.family, **r}


def run_looks(s: Survival, ctxs: dict, store: Store, quick: bool) -> list[dict]:
    """The campaign: at each look, every open row's runs up to that look (in the plan's row order),
    then each open row decided; a decided row that is not knife-edge closes. One row per plan row
    (its last look's), with the look it closed at."""
    looks, rows = looks_of(s, quick), selected(s, quick)
    done: dict[str, dict] = {}
    for look in range(1, looks + 1):
        open_rows = [r for r in rows if r.id not in done]
        want = []
        for r in open_rows:
            n = look_runs(row_runs(s, r, quick), looks)[look - 1]
            want += [*arms(ctxs, r, False, n), *arms(ctxs, r, True, n)]
        store.ensure(want, label=f"look {look} of {looks}")
        for r in open_rows:
            n = look_runs(row_runs(s, r, quick), looks)[look - 1]
            d = decide(s, ctxs, store, r, n, look, looks)
            if look == looks or (d["verdict"] in STOPS and not d["knife_edge"]):
                done[r.id] = {**d, "look": look, "looks": looks, "verdict": SMOKE if quick else d["verdict"]}
                done[r.id]["rule_verdict"] = d["verdict"]  # the rule's own, also under --quick's smoke
    return [done[r.id] for r in rows]


BOOT_SEEDS, BOOT_DRAWS = 20, 2000  # the report's stability check of each verdict (decides nothing)


def bootstrap_agreement(s: Survival, ctxs: dict, store: Store, row: Row, r: dict, quick: bool) -> float:
    """The share of ``BOOT_SEEDS`` paired bootstraps (``change_draws``, ``BOOT_DRAWS`` each) whose sds,
    in place of the closed-form ones, give the row's verdict at the look it closed at: whether the
    verdict stands apart from how its sds are estimated. NaN where the row has no finite effect."""
    c, base = row.claim, s.base
    n = look_runs(row_runs(s, row, quick), r["looks"])[r["look"] - 1]
    x = [store.metric(cell, c.metric) for cell in (*arms(ctxs, row, False, n), *arms(ctxs, row, True, n))]
    z, rel, agree = s.z(row, r["look"], r["looks"]), base.rule["change_margin"], []
    for seed in range(BOOT_SEEDS):
        _, e0, e1, d0, d1 = change_draws(*x, base.best[c.metric], BOOT_DRAWS, seed)
        if not (np.isfinite(e0) and np.isfinite(e1)):
            return math.nan
        _, ci0, ci1, ci = change_intervals(e0, e1, finite_sd(d0), finite_sd(d1), finite_sd(d1 - d0), z)
        agree.append(relative_verdict(ci0[0], ci1[0], ci1[1], ci[0], ci[1], e0, rel) == r["rule_verdict"])
    return float(np.mean(agree))


# --- the design -----------------------------------------------------------------------------------


def pilot(s: Survival, ctxs: dict) -> dict:
    """Every distinct arm's pilot runs (the plan's pilot_runs on its pilot_seed), in this process
    one at a time, each timed in thread CPU: cell -> [(cpu_s, steps or None)]."""
    from bqlmj.config import default_config
    from bqlmj.learner import make_task, run

    n, seed = s.test["pilot_runs"], s.test["pilot_seed"]
    cells = dict.fromkeys(x[:4] for r in s.rows for side in (False, True) for x in arms(ctxs, r, side, n))
    out = {}
    for cell in cells:
        task, method, physics, overrides = cell
        cfg = default_config(task, method, physics=physics, **dict(overrides))
        t = make_task(cfg)
        run(cfg.replace(episodes=1, max_steps=2), 0, seed, t)  # compiled, loaded: not timed
        got = []
        for k in range(n):
            t0 = time.thread_time()
            r = run(cfg, k, seed, t)
            got.append((time.thread_time() - t0, r.get("steps")))
        out[cell] = got
        print(
            f"pilot {task} {method} {physics} {dict(overrides).get('variant', '')}: "
            f"{np.mean([g[0] for g in got]):.3f} CPU-s per run",
            file=sys.stderr,
        )
    return out


def cost_per_run(cell: tuple, base_cell: tuple, pilots: dict, journal_steps: float | None) -> float:
    """A run's thread-CPU seconds: the pilot's CPU per step times the steps a run of ``cell`` takes,
    the base's mean over its journal times the paired pilot runs' ratio (cell over base); where a
    task's runs count no steps, the pilot's CPU per run."""
    mine, base = pilots[cell], pilots[base_cell]
    if journal_steps is None or any(g[1] is None for g in mine + base):
        return float(np.mean([g[0] for g in mine]))
    per_step = sum(g[0] for g in mine) / sum(g[1] for g in mine)
    ratio = sum(g[1] for g in mine) / sum(g[1] for g in base)
    return per_step * journal_steps * ratio


def spread(store: Store, cell: tuple, metric: str) -> np.ndarray:
    """``metric`` of every run the store holds of ``cell`` (its runs 0, 1, ... as drawn)."""
    return store.metric(cell[:4] + (store.drawn(cell),), metric)


def row_powers(s: Survival, row: Row, e0: float, sd0: float, sd1: float, n_now: int, n: int) -> tuple[float, float]:
    """Design powers at n runs per arm (kept: Pr(unchanged); lost: Pr(vanished or reversed)), at the
    last look's z, from the spreads at n_now runs scaled by sqrt(n_now / n), with no credit for
    pairing (the sd of Delta e from the two sides' sds alone)."""
    k = math.sqrt(n_now / n)
    sd0, sd1 = sd0 * k, sd1 * k
    looks = s.test["looks"]
    return change_powers(e0, sd0, sd1, math.hypot(sd0, sd1), s.z(row, looks, looks), s.base.rule["change_margin"])


def design(s: Survival, store: Store, pilots: dict, ctxs: dict) -> dict:
    """Runs per row: the least multiple of 50 runs per arm whose design powers both reach the plan's
    power (``row_powers``), at most max_runs; then the budget (thread CPU if every row ran to its last
    look), the cheapest row first as v1's allocator did: a row whose runs do not fit is cut to the most
    that do (runs of its arms that another row draws cost nothing more)."""
    test, best = s.test, s.base.best
    info = []
    for row in s.rows:
        c = row.claim
        base_arms, changed_arms = arms(ctxs, row, False, 0), arms(ctxs, row, True, 0)
        x0 = [spread(store, cell, c.metric) for cell in base_arms]
        n_now = min(x.size for x in x0)
        x0 = [x[:n_now] for x in x0]
        e0, sd0 = gap_effect(*x0, best[c.metric]), delta_sd(*x0, best[c.metric])
        x1 = [spread(store, cell, c.metric)[:n_now] for cell in changed_arms] if row.physics_row else x0
        sd1 = delta_sd(*x1, best[c.metric]) if min(x.size for x in x1) >= 2 else sd0
        grid = list(range(50, test["max_runs"] + 1, 50)) or [test["max_runs"]]
        need = next((n for n in grid if min(row_powers(s, row, e0, sd0, sd1, n_now, n)) >= test["power"]), math.inf)
        counted = "steps" in tasks.get(c.task).protocol.metrics
        costs = {}
        for arm_cells in (base_arms, changed_arms):
            for cell, base_cell in zip(arm_cells, base_arms):
                steps = float(spread(store, base_cell, "steps").mean()) if counted else None
                costs[cell[:4]] = cost_per_run(cell[:4], base_cell[:4], pilots, steps)
        info.append({"row": row, "e0": e0, "sd0": sd0, "sd1": sd1, "n_now": n_now, "need": need, "costs": costs})
    budget, spent, have, runs = test["budget_cpu_hours"] * 3600, 0.0, {}, {}

    def extra(i: dict, n: int) -> float:
        return sum(max(0, n - max(have.get(k, 0), store.drawn(k + (0,)))) * v for k, v in i["costs"].items())

    pending = list(info)
    while pending:
        i = min(pending, key=lambda i: extra(i, int(min(i["need"], test["max_runs"]))))
        n = int(min(i["need"], test["max_runs"]))
        while n > 50 and spent + extra(i, n) > budget:
            n -= 50
        spent += extra(i, n)
        for k in i["costs"]:
            have[k] = max(have.get(k, 0), n)
        runs[i["row"].id] = n
        pending.remove(i)
    cells = []
    for i in info:
        row, n, need = i["row"], runs[i["row"].id], i["need"]
        kept, lost = row_powers(s, row, i["e0"], i["sd0"], i["sd1"], i["n_now"], n)
        want = int(min(need, test["max_runs"]))
        cells.append(
            {
                "id": row.claim.id,
                "variant": row.change,
                "family": row.family,
                "runs": n,
                "need": need,
                "limit": "budget" if n < want else "max_runs" if not math.isfinite(need) else "",
                "e_base": i["e0"],
                "sd_base": i["sd0"],
                "sd_changed": i["sd1"],
                "spread_runs": i["n_now"],
                "power_kept": kept,
                "power_lost": lost,
                "cpu_s_per_run": {f"{k[1]} {dict(k[3]).get('variant', k[2])}": v for k, v in i["costs"].items()},
            }
        )
    pilot = {json.dumps(list(k)): v for k, v in pilots.items()}
    return {"budget_cpu_seconds": budget, "cpu_seconds": spent, "cells": cells, "pilot": pilot}


def pilot_of(design_file: Path) -> dict:
    """The pilot of an earlier design (its ``pilot``: cell -> [(cpu_s, steps)]), to design again
    without running it; ValueError naming the problem."""
    try:
        raw = json.loads(Path(design_file).read_text())["pilot"]
        return {
            (k[0], k[1], k[2], tuple(tuple(kv) for kv in k[3])): [tuple(g) for g in v]
            for k, v in ((json.loads(k), v) for k, v in raw.items())
        }
    except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
        raise ValueError(f"--pilot {design_file}: not a design.json with its pilot ({e})") from None


# --- the report -----------------------------------------------------------------------------------

CODE = {
    "unchanged": "=",
    "weakened": "-",
    "vanished": "0",
    "reversed": "R",
    "strengthened": "+",
    "no base effect": "·",
    "inconclusive": "?",
    "not testable here": "T",
    SMOKE: "S",
}


def limit_of(r: dict, planned: dict) -> str:
    """What stopped an undecided row: no base effect, the budget's cut, max_runs, or its runs' power."""
    if r["verdict"] in STOPS:
        return "–"
    d = planned.get((r["id"], r["variant"]), {})
    words = []
    if r["verdict"] == "no base effect":
        words.append("the base's interval holds 0")
    if d.get("limit") == "budget":
        words.append(f"budget: {d['runs']} of the {fmt(d['need'])} runs per arm it needs")
    elif d.get("limit") == "max_runs":
        words.append("no count up to max_runs reaches the power")
    words.append(f"MDE {fmt(r['mde'], 3)} at {min(r['n'])} runs")
    return "; ".join(words)


def row_lines(rows: list[dict], planned: dict) -> list[str]:
    iv = lambda ci: f"[{fmt(ci[0], 3)}, {fmt(ci[1], 3)}]"  # noqa: E731
    lines = [
        "| claim | change | m | runs per arm | look | e base [interval] | e changed [interval] | holds | "
        "Delta e [interval] | ±M | power kept, lost | distance | verdict | bootstrap agrees | what limits it |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['id']} | {r['variant']} | {r['m']} | {min(r['n'])} | {r['look']} of {r['looks']} | "
            f"{fmt(r['e_base'], 3)} {iv(r['base_ci'])} | {fmt(r['e_changed'], 3)} {iv(r['changed_ci'])} | "
            f"{'yes' if r['holds'] else 'no'} | {fmt(r['delta'], 3)} {iv(r['ci'])} | "
            f"{fmt(r['rel_margin'] * r['e_base'], 2)} | {fmt(r['power_kept'], 2)}, {fmt(r['power_lost'], 2)} | "
            f"{fmt(r['distance'], 2)} | **{r['verdict']}**{' ‡' if r['knife_edge'] else ''} | "
            f"{fmt(r['bootstrap_agrees'], 2)} | {limit_of(r, planned)} |"
        )
    return lines


def matrix_lines(rows: list[dict]) -> list[str]:
    """Claims x changes at a glance, per task: the verdict's code and Delta e."""
    out = []
    for task in dict.fromkeys(r["task"] for r in rows):
        mine = [r for r in rows if r["task"] == task]
        vs = list(dict.fromkeys(r["variant"] for r in mine))
        out += [f"| {task} | " + " | ".join(vs) + " |", "|---|" + "---|" * len(vs)]
        for cid in dict.fromkeys(r["id"] for r in mine):
            got = {r["variant"]: r for r in mine if r["id"] == cid}
            cells = (f"**{CODE[got[v]['verdict']]}** {fmt(got[v]['delta'], 2)}" if v in got else "" for v in vs)
            out.append(f"| {cid} | " + " | ".join(cells) + " |")
        out.append("")
    return out


COLOUR = {"unchanged": "C0", "weakened": "C3", "vanished": "C3", "reversed": "C3", "strengthened": "C2"}


def figure(rows: list[dict], path: Path) -> None:
    """Per claim, e with its interval on each physics it was run on: the equations and mujoco-native
    (a physics row's two sides; else a variant cell's base, the one with the most runs) and each
    variant; a change's point is coloured by its row's verdict (blue unchanged, red weakened,
    vanished or reversed, green strengthened, black undecided)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ids = list(dict.fromkeys(r["id"] for r in rows))
    cols = min(4, len(ids))
    nrow = -(-len(ids) // cols)
    fig, panels = plt.subplots(nrow, cols, figsize=(3.4 * cols, 2.8 * nrow), squeeze=False)
    for ax in panels.flat[len(ids) :]:
        ax.set_visible(False)
    for ax, cid in zip(panels.flat, ids):
        mine = [r for r in rows if r["id"] == cid]
        phys = next((r for r in mine if r["variant"] == MUJOCO), None)
        bases = sorted((r for r in mine if r["variant"] != MUJOCO), key=lambda r: -min(r["n"]))
        points = []  # (label, e, interval, colour)
        if phys is not None:
            points += [("equations", phys["e_base"], phys["base_ci"], "0.4")]
            points += [(MUJOCO, phys["e_changed"], phys["changed_ci"], COLOUR.get(phys["verdict"], "k"))]
        elif bases:
            points += [(MUJOCO, bases[0]["e_base"], bases[0]["base_ci"], "0.4")]
        points += [
            (r["variant"], r["e_changed"], r["changed_ci"], COLOUR.get(r["verdict"], "k"))
            for r in mine
            if r["variant"] != MUJOCO
        ]
        for i, (_, e, (lo, hi), colour) in enumerate(points):
            if np.isfinite(e) and np.isfinite(lo) and np.isfinite(hi):
                ax.errorbar([i], [e], yerr=[[e - lo], [hi - e]], fmt="o", ms=4, capsize=3, color=colour)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xticks(range(len(points)), [p[0] for p in points], fontsize=7, rotation=25)
        ax.set_title(cid, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    for row in panels:
        row[0].set_ylabel("e (share of the gap closed)", fontsize=8)
    fig.suptitle("e on each physics [interval at its row's z]; blue unchanged, red lost, black undecided", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(s: Survival, rows: list[dict], made: dict, again: list, frozen, quick: bool, planned: dict) -> str:
    base, test = s.base, s.test
    rel, looks = base.rule["change_margin"], looks_of(s, quick)
    tally = {v: sum(r["verdict"] == v for r in rows) for v in (*CHANGE_VERDICTS_V4, SMOKE)}
    parts = made["parts"]
    kinds = (
        ("physics rows (the equations to mujoco-native)", [r for r in rows if r["variant"] == MUJOCO]),
        *(
            (
                f"{t} variant cells (mujoco-native to a variant)",
                [r for r in rows if r["task"] == t and r["variant"] != MUJOCO],
            )
            for t in dict.fromkeys(r["task"] for r in rows)
        ),
    )
    head = (
        f"**Smoke test (`--quick`)**: {QUICK['runs']} runs per arm, small budgets, {len(rows)} rows; every verdict "
        f"reads `{SMOKE}`. Not evidence.\n"
        if quick
        else "**The campaign under its plan**: rows, families, rule, looks and runs per row were committed before "
        "these runs.\n"
    )
    families = ", ".join(f"{f} {s.m(f)}" for f in dict.fromkeys(r.family for r in s.rows))
    lines = [
        "# Where the physics matters: the claims on MuJoCo and its variants\n",
        head,
        f"Plan `{s.path.name}` sha256 `{s.sha256}`, "
        + (f"frozen in commit `{frozen}`." if frozen else "**not committed as it is** (not frozen).")
        + "  ",
        f"Base plan: v{base.doc.get('version', '?')} (`{base.path.name}` sha256 `{base.sha256[:16]}…`), its rule and "
        f"preset `{base.doc['preset']}`; seed {base.seed}: run k of every cell uses SeedSequence(seed, "
        "spawn_key=(k,)) on both sides of a row, so they pair. Borrowed, read only: "
        f"`{shown(s.folder('equations'))}/` and `{shown(s.folder(MUJOCO))}/`.  ",
        f"To regenerate this page from the journal, with no new run: `python -m analysis.survival {' '.join(again)}`  ",
        f"Runs made {parts[0]['start']} to {parts[-1]['end']}: {made['runs']} runs in {made['wall_s']} s wall over "
        f"{len(parts)} part(s), workers {', '.join(str(p.get('workers', '?')) for p in parts)}, load "
        f"{', '.join(str(p.get('load', '?')) for p in parts)} at the parts' ends; commits "
        f"{', '.join(dict.fromkeys(p.get('commit') or '?' for p in parts))} (`session.json`).\n",
        "## Verdicts\n",
        f"{len(rows)} rows: " + ", ".join(f"{k} {v}" for k, v in tally.items() if v) + ".\n",
        *(
            f"- {name}: {sum(r['verdict'] in STOPS for r in mine)} of {len(mine)} decided; holds on the changed "
            f"physics {sum(bool(r['holds']) for r in mine)} of {len(mine)}."
            for name, mine in kinds
            if mine
        ),
        "",
        "How to read: e is plan v4's effect, the share of the baseline's gap to the metric's best value that the "
        "backward-Q method closes, on the row's base (the equations for a physics row, mujoco-native for a variant) "
        "and on its change. Delta e = e changed - e base, run k of both sides paired; sds in closed form "
        "(`stats.confirmatory.change_sds`), no resampling. Every interval at the look's O'Brien-Fleming z "
        f"for 1 - {fmt(test['alpha'])}/m over {looks} look(s), m the row's family ({families}). The rule "
        f"(`stats.confirmatory.relative_verdicts`, margin M = {fmt(rel)} x the base's e, first match): no base "
        "effect (the base's interval holds 0), reversed, vanished (Delta e < 0 shown, the changed e inside ±M), "
        f"unchanged (Delta e inside ±M: losing {fmt(rel)} of the effect is excluded), weakened, strengthened, "
        "inconclusive. Holds: the changed e's interval excludes 0. A row closes at the first look whose verdict "
        "is decided and not knife-edge (‡: within the sd's own error of a boundary). Power (simulated by the "
        "rule at the row's own sds): of 'unchanged' if the effect is kept, of 'vanished or reversed' if it is "
        f"lost. Distance: to the nearest boundary, in sd units. Bootstrap agrees: the share of {BOOT_SEEDS} paired "
        f"bootstraps ({BOOT_DRAWS} draws each, seeds 0-{BOOT_SEEDS - 1}) whose sds, in place of the closed form's, "
        "give the same verdict at the row's closing look (a check of the verdict; it decides nothing).\n",
        *matrix_lines(rows),
        "Codes: **=** unchanged, **-** weakened, **0** vanished, **R** reversed, **+** strengthened, **·** no base "
        "effect, **?** inconclusive, **T** not testable here.\n",
        "![e on the base and on each change](survival.png)\n",
        "## Every row\n",
        *row_lines(rows, planned),
        "",
        "Changes: `mujoco-native`: MuJoCo's own mj_step (semi-implicit Euler) against Eqs. (13)-(16); "
        + "; ".join(
            f"`{v}`: {tasks.get(t).physics.variants[v].title}" for t, vs in s.doc["variants"].items() for v in vs
        )
        + ".\n",
    ]
    return "\n".join(lines) + "\n"


# --- the command line -----------------------------------------------------------------------------


def main(argv=None) -> int:
    """The command line: 0 done, 2 for a bad input, 1 if a file cannot be written, 130 when
    interrupted (the journal keeps every finished run)."""
    return guarded_main("analysis.survival", _main, argv)


def _main(argv) -> int:
    prog = "analysis.survival"
    ap = argparse.ArgumentParser(prog=f"python -m {prog}", description=__doc__.split("\n\n")[0])
    ap.add_argument("--plan", type=Path, default=PLAN, help="the campaign's plan (default: analysis/survival.toml)")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="where the report goes (default: analysis/report/survival; --design: survival-design/; "
        "--quick: survival-quick/)",
    )
    mode_group = ap.add_mutually_exclusive_group()
    mode_group.add_argument("--design", action="store_true", help="set the runs per row: design.json and [runs]")
    mode_group.add_argument("--quick", action="store_true", help="a smoke test: two rows, a few runs, into scratch")
    ap.add_argument("--pilot", type=Path, help="with --design: reuse this design.json's pilot instead of running one")
    execution_arguments(ap, seed=False)  # plan v4's seed pairs the runs with the borrowed ones
    plan_session_arguments(ap)
    args = ap.parse_args(argv)
    try:
        s = load(args.plan)
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    if args.pilot and not args.design:
        print(f"{prog}: error: --pilot is for --design", file=sys.stderr)
        return 2
    mode = "design" if args.design else "quick" if args.quick else "campaign"
    args.out = args.out or {"design": Path("survival-design"), "quick": Path("survival-quick")}.get(mode, OUT)
    if args.workers < 1:
        print(f"{prog}: error: --workers must be >= 1", file=sys.stderr)
        return 2
    frozen = s.frozen_in()
    if mode == "campaign":
        missing = [r.id for r in s.rows if r.id not in s.runs]
        if missing:
            print(f"{prog}: error: {args.plan} has no [runs] for {missing[0]}: run --design first", file=sys.stderr)
            return 2
        if refused_unfrozen(args, frozen, prog):
            return 2
    made_by = s.sha256 if mode != "design" else f"pilot-seed-{s.test['pilot_seed']}"
    ctxs = contexts(s, quick=mode == "quick", workers=args.workers)
    for ctx in ctxs.values():
        ctx.out = args.out
    store = stamped_store(args, ctxs[MUJOCO], made_by, prog)
    if store is None:
        return 2
    if mode != "quick":
        for physics, ctx in ctxs.items():
            folder, sha = s.folder(physics), s.base.sha256
            stamp = folder / "plan.sha256"
            if not (folder / "runs.jsonl.gz").is_file() or not stamp.is_file() or stamp.read_text().strip() != sha:
                print(
                    f"{prog}: error: {folder} holds no compact journal of the base plan (sha256 {sha[:16]})",
                    file=sys.stderr,
                )
                return 2
            try:
                store.borrow(Store.read_only(ctx, folder))
            except ValueError as e:
                print(f"{prog}: error: {e}", file=sys.stderr)
                return 2
    if mode == "design":
        try:
            pilots = pilot_of(args.pilot) if args.pilot else pilot(s, ctxs)
        except ValueError as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 2
        d = design(s, store, pilots, ctxs)
        dump_json(args.out / "design.json", d)
        atomic(args.out / "runs.toml", runs_table(d) + "\n")
        cut = [c for c in d["cells"] if c["limit"]]
        print(
            f"design: {args.out / 'design.json'}; [runs] in {args.out / 'runs.toml'}; {len(cut)} of {len(d['cells'])} "
            f"rows limited; {d['cpu_seconds'] / 3600:.1f} of {d['budget_cpu_seconds'] / 3600:.1f} CPU-hours at most"
        )
        return 0
    campaign = Campaign(args.out / "session.json", store, args.resume, args.workers)
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            rows = run_looks(s, ctxs, store, mode == "quick")
    except (KeyboardInterrupt, *RUN_FAULTS) as e:
        return campaign.stop(prog, e)
    made = campaign.end("finished")
    by_id = {r.id: r for r in selected(s, mode == "quick")}
    rows = [
        {
            **r,
            "m": s.m(r["family"]),
            "bootstrap_agrees": bootstrap_agreement(
                s, ctxs, store, by_id[f"{r['id']} @ {r['variant']}"], r, mode == "quick"
            ),
        }
        for r in rows
    ]
    write_csv(args.out / "survival.csv", [flat_row(r) for r in rows])
    figure(rows, args.out / "survival.png")
    design_file = args.out / "design.json"  # the design the plan's [runs] came from, kept beside the report
    planned = {}
    if design_file.is_file():
        planned = {(c["id"], c["variant"]): c for c in json.loads(design_file.read_text())["cells"]}
    again = [
        *(["--plan", shown(args.plan)] if args.plan != PLAN else []),
        *(["--out", shown(args.out)] if args.out != OUT else []),
    ]
    again += ["--quick"] * (mode == "quick") + ["--resume"]  # what rewrites this page: the same bytes on any machine
    atomic(args.out / "survival.md", report(s, rows, made, again, frozen, mode == "quick", planned))
    print(f"report: {args.out / 'survival.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
