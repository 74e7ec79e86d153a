"""The paper's claims, each a comparison with a verdict (see analysis/stats.py for the rule).

1. Cliff: Sarsa has lower LE than Q-learning; Q-learning has lower TS than Sarsa (Table 1);
   Q-learning needs fewer steps from P than Sarsa (13.74 against 15.8, Example 1's text).
2. Cliff: each method with backward Q-learning has lower LE and lower TS (Table 2 vs 1);
   BQQ, BQSA and BQESL need fewer steps from P than Q, Sarsa and ESL (13, 13.02, 13.4
   against 13.74, 15.8, 13.8, at the paper's alpha_b of that text: 0.9, 0.9, 0.3);
   "BQQ can always learn the optimum path": 13 steps from P in every run.
3. Mountain car: each backward combination lowers LE and TLE and raises success (Table 4 vs 3).
4. Cart-pole: each backward combination needs fewer trials (Table 6 vs 5).
5. Orderings: ESL has the lowest LE (Tables 1, 3), EQL the lowest TS (Table 1), ESL the
   highest success (Table 3), SA-Q the fewest trials (Table 5) -- each tested against
   the best of the other methods here.

The claims are one family: their p-values are Holm-adjusted together. A claim that
compares baseline rows only (groups 1 and 5) is "fitted" under a preset whose open
choices were fitted on those rows (``FITTED_PRESETS``): its verdict would be circular,
and is shown only as what it would have been.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analysis.common import flat_row, fmt, write_csv
from analysis.stats.exploratory import adjust, bootstrap_ci, compare
from analysis.paper import COLUMN
from analysis.paper_table import T1, T2, T3, T4, T5, T6
from bqlmj import methods
from bqlmj.tasks.cliffwalk import BOTTOM_LEFT, shortest_path_length

OPTIMAL_P = shortest_path_length(BOTTOM_LEFT)  # 13
# Values a metric cannot pass (a ceiling or floor): the "not testable here" check.
BOUNDS = {"success": (1.0, 0.0), "TS": (397.0,), "P_steps": (float(OPTIMAL_P), 40.0), "trials": (5000.0,)}
FITTED_PRESETS = ("paper-calibrated", "literal")


def paper_value(method, metric):
    base, backward = methods.get(method)
    for t in (T1, T2, T3, T4, T5, T6):
        if base.name in t.paper and backward == t.backward:
            yield t.task, t.paper[base.name].get(COLUMN[metric])


@dataclass
class Claim:
    group: int
    task: str
    metric: str
    a: str
    b: str | tuple  # a method, or the methods among which the best other is taken
    direction: str  # a is lower / higher than b
    a_over: dict = field(default_factory=dict)  # overrides of a's configuration the claim states

    def text(self, b):
        over = f" (alpha_b {self.a_over['alpha_b']})" if "alpha_b" in self.a_over else ""
        return f"{self.task}: {self.a}{over} {self.direction} {self.metric} than {b}"

    @property
    def baseline_only(self) -> bool:
        return not methods.get(self.a)[1]  # a is no backward method


P_CLAIMS = {"bq-q": ("q", 0.9), "bq-sarsa": ("sarsa", 0.9), "bq-esl": ("esl", 0.3)}  # the alpha_b of the text


def claims() -> list[Claim]:
    out = [
        Claim(1, "cliffwalk", "LE", "sarsa", "q", "lower"),
        Claim(1, "cliffwalk", "TS", "q", "sarsa", "lower"),
        Claim(1, "cliffwalk", "P_steps", "q", "sarsa", "lower"),
    ]
    for base in T1.paper:
        out += [Claim(2, "cliffwalk", m, f"bq-{base}", base, "lower") for m in ("LE", "TS")]
    out += [Claim(2, "cliffwalk", "P_steps", a, b, "lower", {"alpha_b": ab}) for a, (b, ab) in P_CLAIMS.items()]
    for base in T3.paper:
        out += [
            Claim(3, "mountaincar", "LE", f"bq-{base}", base, "lower"),
            Claim(3, "mountaincar", "TLE", f"bq-{base}", base, "lower"),
            Claim(3, "mountaincar", "success", f"bq-{base}", base, "higher"),
        ]
    out += [Claim(4, "cartpole", "trials", f"bq-{base}", base, "lower") for base in T5.paper]
    six = tuple(T1.paper)
    out += [
        Claim(5, "cliffwalk", "LE", "esl", six, "lower"),
        Claim(5, "cliffwalk", "TS", "eql", six, "lower"),
        Claim(5, "mountaincar", "LE", "esl", six, "lower"),
        Claim(5, "mountaincar", "success", "esl", six, "higher"),
        Claim(5, "cartpole", "trials", "sa-q", tuple(T5.paper), "lower"),
    ]
    return out


ALWAYS_OPTIMAL = ("bq-q", {"alpha_b": 0.9})  # "BQQ can always learn the optimum path"


def _default_cell_for(ctx):
    return lambda task, m, **over: ctx.cell(task, m, **over)


def cells(ctx, cell_for=None):
    cell_for = cell_for or _default_cell_for(ctx)
    out = []
    for c in claims():
        out.append(cell_for(c.task, c.a, **c.a_over))
        out += [cell_for(c.task, m) for m in (c.b if isinstance(c.b, tuple) else (c.b,))]
    out.append(cell_for("cliffwalk", ALWAYS_OPTIMAL[0], **ALWAYS_OPTIMAL[1]))
    return out


def compare_all(selected, store, cell_for) -> list[dict]:
    """The comparisons of the claims ``selected``, Holm-adjusted as one family, with their verdicts."""
    results = []
    for c in selected:
        values = lambda m, over={}: store.metric(cell_for(c.task, m, **over), c.metric)  # noqa: E731
        b = c.b
        if isinstance(b, tuple):  # the best of the others, by our medians
            others = [m for m in b if m != c.a]
            sign = -1 if c.direction == "higher" else 1
            b = min(others, key=lambda m: sign * np.nanmedian(values(m)))
        pa = dict(paper_value(c.a, c.metric)).get(c.task)
        pb = dict(paper_value(b, c.metric)).get(c.task)
        paper_effect = pa - pb if pa is not None and pb is not None else None
        r = compare(values(c.a, c.a_over), values(b), c.direction, paper_effect, BOUNDS.get(c.metric, ()))
        results.append({"group": c.group, "claim": c.text(b), "baseline_only": c.baseline_only, **r})
    results = adjust(results)
    for r in results:
        r["held_out_verdict"] = r["verdict"]
    return results


def evaluate(ctx, store, cell_for=None) -> list[dict]:
    """Every claim's comparison, Holm-adjusted as one family, with its verdict."""
    cell_for = cell_for or _default_cell_for(ctx)
    results = compare_all(claims(), store, cell_for)
    fitted = ctx.preset in FITTED_PRESETS
    for r in results:
        if fitted and r["baseline_only"]:
            r["verdict"] = "fitted"
    method, over = ALWAYS_OPTIMAL
    p = store.metric(cell_for("cliffwalk", method, **over), "P_steps")
    hit = (p == OPTIMAL_P).astype(float)
    lo, hi = bootstrap_ci(hit)
    verdict = "replicated" if hit.all() else "not replicated"  # "always": one run off the path refutes it
    results.append(
        {
            "group": 2,
            "claim": f"cliffwalk: bq-q (alpha_b {over['alpha_b']}) always learns the optimum "
            f"path from P ({OPTIMAL_P} steps in every run)",
            "paper_effect": 1.0,
            "effect": float(hit.mean()),
            "ci": (lo, hi),
            "p": float("nan"),
            "p_holm": float("nan"),
            "verdict": verdict,
            "held_out_verdict": verdict,
            "n": (p.size, 0),
            "nan": (int(np.isnan(p).sum()), 0),
            "mean_diff": float("nan"),
            "baseline_only": False,
        }
    )
    return results


SMOKE = "smoke"  # the verdict shown for every claim of a --quick run: too few runs to be evidence


def table(results, smoke: bool = False) -> str:
    lines = [
        "| # | claim | paper effect | our shift [95% CI] | mean diff | p | p (Holm) | runs (NaN) | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        ci = r["ci"]
        n, nan = r["n"], r["nan"]
        runs = f"{n[0]}, {n[1]}" + (f" ({nan[0]}, {nan[1]})" if any(nan) else "")
        verdict = SMOKE if smoke else r["verdict"]
        if verdict == "fitted":
            verdict = f"fitted (held out it would read: {r['held_out_verdict']})"
        elif verdict == "not testable here":
            verdict = f"not testable here (both at {fmt(r['bound'])})"
        lines.append(
            f"| {r['group']} | {r['claim']} | {fmt(r['paper_effect'])} | {fmt(r['effect'])} "
            f"[{fmt(ci[0])}, {fmt(ci[1])}] | {fmt(r['mean_diff'])} | {fmt(r['p'], 3)} | "
            f"{fmt(r.get('p_holm'), 3)} | {runs} | **{verdict}** |"
        )
    return "\n".join(lines)


VERDICTS = ("replicated", "not replicated", "inconclusive", "not testable here", "fitted")


def report(ctx, store) -> tuple[str, list[dict]]:
    results = evaluate(ctx, store)
    write_csv(ctx.out / "claims.csv", [flat_row({**r, "preset": ctx.preset}) for r in results])
    counts = {SMOKE: len(results)} if ctx.quick else {v: sum(r["verdict"] == v for r in results) for v in VERDICTS}
    head = (
        "### The paper's claims\n\n"
        f"Preset `{ctx.preset}`. Effect = the Hodges-Lehmann shift of A against B (median of the pairwise "
        "differences) with its 95% interval; the mean difference beside it; p = two-sided Mann-Whitney, "
        "Holm-adjusted over the family. Verdict rule in `analysis/stats.py`. For the optimum-path claim: the "
        "share of runs with 13 steps from P. "
        + (
            "Claims between baseline rows only are **fitted** under this preset (the open choices were fitted "
            "on those rows) and are not evidence. "
            if ctx.preset in FITTED_PRESETS
            else ""
        )
        + f"Totals: {counts}. `claims.csv`.\n\n"
    )
    return head + table(results, smoke=ctx.quick) + "\n", results


def across(named_contexts: dict, store, title: str, note: str) -> str:
    """Each claim's verdict under several contexts (physics or presets), side by side."""
    results = {name: evaluate(ctx, store) for name, ctx in named_contexts.items()}
    names = list(results)
    lines = [
        f"## {title}\n",
        note + "\n",
        "| claim | " + " | ".join(names) + " | depends on the choice? |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    for i, r in enumerate(results[names[0]]):
        cells, seen = [], set()
        for n in names:
            x = results[n][i]
            other = x["claim"].split(" than ")[-1]
            vs = f", vs {other}" if x["claim"] != r["claim"] else ""  # the "best other" may differ
            cells.append(f"{SMOKE if named_contexts[n].quick else x['verdict']} ({fmt(x['effect'])}{vs})")
            seen.add(x["held_out_verdict"])
        depends = SMOKE if named_contexts[names[0]].quick else "yes" if len(seen) > 1 else "no"
        lines.append(f"| {r['claim']} | " + " | ".join(cells) + f" | {depends} |")
    return "\n".join(lines) + "\n"


def across_physics(contexts, store) -> str:
    return across(
        {ctx.physics: ctx for ctx in contexts},
        store,
        "The claims across physics",
        "Same seeds and run counts under each physics; `mujoco` is `equations` to rounding (identical runs "
        "until rounding separates them, see the README), `mujoco-native` integrates differently. "
        '"depends" compares the verdicts as if held out.',
    )
