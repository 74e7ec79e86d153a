"""The rows' cells: each row's two arms (the base physics and the changed one) at a look's runs."""

from __future__ import annotations

from analysis.store import Context
from analysis.survival.plan import MUJOCO, QUICK, Row, Survival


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
