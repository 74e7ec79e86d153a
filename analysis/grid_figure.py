"""Figs. 5 and 13 (their grids: ``analysis.paper``): a 5 x 5 alpha_b x gamma_b grid of BQSA runs as two heatmaps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.common import fmt, save_png, write_csv
from analysis.paper import FIGURES as GRIDS


@dataclass
class Grid:
    figure: int
    task: str
    alpha_b: tuple
    gamma_b: tuple
    metrics: tuple  # two metrics, one heatmap each
    paper_choice: tuple  # the (alpha_b, gamma_b) the paper picks from its figure
    method: str = "bq-sarsa"

    def cell(self, ctx, a, g):
        return ctx.cell(self.task, self.method, alpha_b=a, gamma_b=g)

    def cells(self, ctx):
        return [self.cell(ctx, a, g) for a in self.alpha_b for g in self.gamma_b]

    def report(self, ctx, store) -> str:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        means = {
            m: np.array(
                [[np.nanmean(store.metric(self.cell(ctx, a, g), m)) for g in self.gamma_b] for a in self.alpha_b]
            )
            for m in self.metrics
        }
        rows = [
            {"alpha_b": a, "gamma_b": g, **{m: means[m][i, j] for m in self.metrics}}
            for i, a in enumerate(self.alpha_b)
            for j, g in enumerate(self.gamma_b)
        ]
        write_csv(ctx.out / f"fig{self.figure}.csv", rows)
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        for ax, m in zip(axes, self.metrics):
            im = ax.imshow(means[m], origin="lower", cmap="viridis_r" if m != "success" else "viridis")
            ax.set_xticks(range(len(self.gamma_b)), [str(g) for g in self.gamma_b])
            ax.set_yticks(range(len(self.alpha_b)), [str(a) for a in self.alpha_b])
            ax.set_xlabel("gamma_b")
            ax.set_ylabel("alpha_b")
            ax.set_title(f"{self.method} {self.task}: mean {m}")
            for i in range(len(self.alpha_b)):
                for j in range(len(self.gamma_b)):
                    ax.text(j, i, fmt(means[m][i, j], 4), ha="center", va="center", fontsize=7, color="w")
            fig.colorbar(im, ax=ax, shrink=0.8)
        fig.tight_layout()
        path = ctx.out / f"fig{self.figure}.png"
        save_png(fig, path, dpi=110, stamp=True)
        best = {}
        for m in self.metrics:
            grid = -means[m] if m == "success" else means[m]
            i, j = np.unravel_index(np.nanargmin(grid), grid.shape)
            best[m] = (self.alpha_b[i], self.gamma_b[j], means[m][i, j])
        runs = self.cells(ctx)[0][4]
        lines = [
            f"### Fig. {self.figure}: {self.method} on the {self.task}, alpha_b x gamma_b\n",
            f"![fig{self.figure}]({ctx.out.name}/fig{self.figure}.png)\n",
            f"{runs} runs per cell (`fig{self.figure}.csv`). The paper picks alpha_b = {self.paper_choice[0]}, "
            f'gamma_b = {self.paper_choice[1]} ("better when alpha_b is smaller and gamma_b is bigger").',
        ]
        for m, (a, g, v) in best.items():
            pa, pg = self.paper_choice
            i, j = self.alpha_b.index(pa), self.gamma_b.index(pg)
            lines.append(
                f"Best mean {m} here: alpha_b = {a}, gamma_b = {g} ({fmt(v)}); at the paper's choice: "
                f"{fmt(means[m][i, j])}."
            )
        return "\n".join(lines) + "\n"


FIGURES = tuple(Grid(n, **f) for n, f in GRIDS.items())
FIG5, FIG13 = FIGURES
