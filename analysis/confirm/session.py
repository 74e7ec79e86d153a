"""A confirmatory session: the plan, the context its runs are made in (physics, seed, workers) and
its mode, and from them the run counts, the looks and the cells every claim, trend and table asks for."""

from __future__ import annotations

from dataclasses import dataclass

from analysis.store import PAPER_RUNS, QUICK_RUNS, Context
from analysis.confirm.kinds import TREND, kind
from analysis.paper_table import T1, T2, T3, T4, T5, T6
from analysis.plan import Claim, Plan, Trend
from analysis.stats.confirmatory import look_runs
from bqlmj import tasks

TABLES = (T1, T2, T3, T4, T5, T6)


@dataclass
class Session:
    plan: Plan
    ctx: Context
    mode: str  # "confirmatory", "exploratory" or "quick"
    paper_runs: bool = False  # the paper's run counts in place of the plan's (a re-run on costlier physics)

    def runs(self, item: Claim | Trend) -> int:
        if self.mode == "quick":
            return QUICK_RUNS[item.task]
        if self.mode == "exploratory" or self.paper_runs:
            return PAPER_RUNS[item.task]
        return item.runs

    def looks(self) -> int:
        """Looks per claim (the plan's; one for the exploratory runs, which decide nothing)."""
        return 1 if self.mode == "exploratory" else self.plan.looks

    def here(self, task: str) -> bool:
        """Whether the task has this session's physics: a MuJoCo session leaves out the cliff walk
        (no physics), whose claims the equations' session decides once for both."""
        return self.ctx.physics in tasks.get(task).physics.choices

    def claims(self) -> list[Claim]:
        return [c for c in self.plan.claims if self.here(c.task)]

    def trends(self) -> list[Trend]:
        return [t for t in self.plan.trends if self.here(t.task)]

    def tables(self):
        return [t for t in TABLES if self.here(t.task)]

    def claim_cells(self, c: Claim, n: int | None = None) -> tuple[tuple, tuple]:
        n = self.runs(c) if n is None else n
        return (self.ctx.cell(c.task, c.a, runs=n, **c.a_over), self.ctx.cell(c.task, c.b, runs=n, **c.b_over))

    def cells(self, look: int | None = None, pending=None) -> list[tuple]:
        """The cells of look ``look`` (1-based; None: the last) for the claims ``pending`` (default
        all): their runs at that look's share; at the last look, the trends' and tables' too."""
        K = self.looks()
        look = K if look is None else look
        pending = self.claims() if pending is None else pending
        out = [x for c in pending if kind(c).draws(look, K) for x in self.claim_cells(c, self.look_n(c, look))]
        if look == K:
            out += [x for t in self.trends() for row in TREND.cells(self, t) for x in row]
            out += [c for t in self.tables() for c in t.cells(self.ctx)]
        return out

    def look_n(self, c: Claim, look: int) -> int:
        return look_runs(self.runs(c), self.looks())[look - 1]
