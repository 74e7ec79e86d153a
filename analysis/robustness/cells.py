"""The study's cells: each claim's two arms on a variant, the runs each needs, the base's journal."""

from __future__ import annotations

from analysis.plan import Claim
from analysis.robustness.plan import QUICK, Study, base_runs
from analysis.store import Context, Store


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
