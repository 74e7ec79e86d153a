"""The paper's Tables 1-6 (their numbers: ``analysis.paper``), each re-run beside the paper's numbers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.common import fmt, write_csv
from analysis.paper import COLUMN, TABLES as NUMBERS
from analysis.stats.exploratory import bootstrap_ci
from bqlmj.config import default_config

NAMES = {
    "q": "Q-learning",
    "sarsa": "Sarsa algorithm",
    "adaptive-q": "Adaptive Q-learning",
    "eql": "EQL",
    "esl": "ESL",
    "sa-q": "SA-Q-learning",
}
SHOWN = {  # our metrics each table shows, with the paper's column where it has one (``COLUMN``)
    "cliffwalk": ("LE", "cumulative", "TS", "success", "P_steps"),
    "mountaincar": ("LE", "cumulative", "TLE", "success"),
    "cartpole": ("trials", "failed"),
}
SPREAD = {"cliffwalk": "LE", "mountaincar": "LE", "cartpole": "trials"}  # the paper's "Std." column


@dataclass
class Table:
    number: int
    title: str
    task: str
    backward: bool
    paper: dict  # method -> {paper column: value}, in the paper's row order

    @property
    def methods(self):
        return [("bq-" if self.backward else "") + m for m in self.paper]

    def cells(self, ctx):
        return [ctx.cell(self.task, m) for m in self.methods]

    def report(self, ctx, store) -> tuple[str, list[dict]]:
        """Markdown section and CSV rows: paper's value, our mean, std and 95% CI per column."""
        rows, lines = [], []
        cols = {m: COLUMN.get(m) for m in SHOWN[self.task]}
        head = ["method", "alpha", "gamma"] + (["alpha_b", "gamma_b"] if self.backward else [])
        head += [f"{c} (paper / ours)" for c in cols] + [f"Std. {SPREAD[self.task]} (paper / ours)", "time_s (ours)"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for base, m in zip(self.paper, self.methods):
            cell = ctx.cell(self.task, m)
            cfg = default_config(self.task, m, preset=ctx.preset)
            alpha = "ada." if base in ("eql", "esl") else fmt(cfg.alpha)
            row = {"table": self.number, "method": m, "alpha": alpha, "gamma": cfg.gamma, "runs": cell.runs}
            cells = [NAMES[base], alpha, fmt(cfg.gamma)]
            if self.backward:
                row.update(alpha_b=cfg.alpha_b, gamma_b=cfg.gamma_b)
                cells += [fmt(cfg.alpha_b), fmt(cfg.gamma_b)]
            for ours, theirs in cols.items():
                v = store.metric(cell, ours)
                v = v[np.isfinite(v)]
                mean = float(v.mean()) if v.size else float("nan")
                std = float(v.std(ddof=1)) if v.size > 1 else float("nan")
                lo, hi = bootstrap_ci(v) if v.size > 1 else (float("nan"), float("nan"))
                paper = self.paper[base].get(theirs) if theirs else None
                row.update(
                    {
                        f"{ours}_paper": paper,
                        f"{ours}_mean": mean,
                        f"{ours}_std": std,
                        f"{ours}_ci_low": lo,
                        f"{ours}_ci_high": hi,
                    }
                )
                cells.append(f"{fmt(paper)} / **{fmt(mean)}** ± {fmt(std, 3)} [{fmt(lo)}, {fmt(hi)}]")
            spread = self.paper[base].get("Std.")
            cells.append(f"{fmt(spread)} / {fmt(row[f'{SPREAD[self.task]}_std'], 4)}")
            t = store.metric(cell, "time_s")
            cells.append(fmt(float(t.mean()), 3))
            row["time_s_mean"] = float(t.mean())
            rows.append(row)
            lines.append("| " + " | ".join(cells) + " |")
        write_csv(ctx.out / f"table{self.number}.csv", rows)
        runs = self.cells(ctx)[0][4]
        text = (
            f"### Table {self.number}: {self.title}\n\n{runs} runs per method; ours: mean ± std "
            f"[95% bootstrap CI of the mean]. `table{self.number}.csv`.\n\n" + "\n".join(lines) + "\n"
        )
        return text, rows


TABLES = tuple(Table(n, **t) for n, t in NUMBERS.items())
T1, T2, T3, T4, T5, T6 = TABLES
