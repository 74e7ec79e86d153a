"""Learning curves: episode length (cart-pole: trial length) per episode, mean and 25-75% band across
runs, each method with and without backward Q-learning, per task (the runs of Tables 1-6)."""

from __future__ import annotations

from analysis.common import save_png
from analysis.paper_table import T1, T3, T5
from bqlmj import tasks
from bqlmj.results import curve_band


def cells(ctx):
    return [ctx.cell(t.task, m) for t in (T1, T3, T5) for base in t.paper for m in (base, f"bq-{base}")]


def report(ctx, store) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = ["### Learning curves\n"]
    for table in (T1, T3, T5):
        bases = list(table.paper)
        fig, axes = plt.subplots(1, len(bases), figsize=(3.2 * len(bases), 3), sharey=True, squeeze=False)
        for ax, base in zip(axes[0], bases):
            for m, color in ((base, "tab:blue"), (f"bq-{base}", "tab:red")):
                episode, mean, lo, hi = curve_band([r["curve"] for r in store.rows(ctx.cell(table.task, m))], least=3)
                x = episode + 1
                ax.plot(x, mean, color=color, lw=1, label=m)
                ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
            ax.set_yscale("log")
            ax.set_title(base, fontsize=9)
            ax.set_xlabel(tasks.get(table.task).presentation.episode_name.removesuffix("s"))  # trial, episode
            ax.legend(fontsize=7)
        axes[0][0].set_ylabel("steps (log)")
        fig.suptitle(
            f"{table.task}: steps per learning episode (mean, 25-75% band; shown while >= 10% of "
            "the runs are still learning)",
            fontsize=10,
        )
        fig.tight_layout()
        path = ctx.out / f"curves_{table.task}.png"
        save_png(fig, path, dpi=100, stamp=True)
        out.append(f"![{table.task}]({ctx.out.name}/curves_{table.task}.png)\n")  # relative to REPRODUCTION.md
    return "\n".join(out)
