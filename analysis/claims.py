"""The paper's claims, each a comparison with a verdict (see analysis/stats.py for the rule).

1. Cliff: Sarsa has lower LE than Q-learning; Q-learning has lower TS than Sarsa (Table 1).
2. Cliff: each method with backward Q-learning has lower LE and lower TS (Table 2 vs 1);
   BQQ reaches the optimal TS, 397, in every run.
3. Mountain car: each backward combination lowers LE and TLE and raises success (Table 4 vs 3).
4. Cart-pole: each backward combination needs fewer trials (Table 6 vs 5).
5. Orderings: ESL has the lowest LE (Tables 1, 3), EQL the lowest TS (Table 1), ESL the
   highest success (Table 3), SA-Q the fewest trials (Table 5) -- each tested against
   the best of the other methods here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.common import fmt, write_csv
from analysis.stats import bootstrap_ci, compare
from analysis.table1 import TABLE as T1
from analysis.table2 import TABLE as T2
from analysis.table3 import TABLE as T3
from analysis.table4 import TABLE as T4
from analysis.table5 import TABLE as T5
from analysis.table6 import TABLE as T6

PAPER_COL = {"LE": "LE", "TS": "TS", "TLE": "TLE", "success": "Success", "trials": "Trial"}


def paper_value(method, metric):
    for t in (T1, T2, T3, T4, T5, T6):
        base = method.removeprefix("bq-")
        if base in t.paper and method.startswith("bq-") == t.backward:
            yield t.task, t.paper[base].get(PAPER_COL[metric])


@dataclass
class Claim:
    group: int
    task: str
    metric: str
    a: str
    b: str | tuple  # a method, or the methods among which the best other is taken
    direction: str  # mean(a) is lower / higher than mean(b)

    def text(self, b):
        return f"{self.task}: {self.a} {self.direction} {self.metric} than {b}"


def claims() -> list[Claim]:
    out = [Claim(1, "cliffwalk", "LE", "sarsa", "q", "lower"), Claim(1, "cliffwalk", "TS", "q", "sarsa", "lower")]
    for base in T1.paper:
        out += [Claim(2, "cliffwalk", m, f"bq-{base}", base, "lower") for m in ("LE", "TS")]
    for base in T3.paper:
        out += [Claim(3, "mountaincar", "LE", f"bq-{base}", base, "lower"),
                Claim(3, "mountaincar", "TLE", f"bq-{base}", base, "lower"),
                Claim(3, "mountaincar", "success", f"bq-{base}", base, "higher")]
    out += [Claim(4, "cartpole", "trials", f"bq-{base}", base, "lower") for base in T5.paper]
    six = tuple(T1.paper)
    out += [Claim(5, "cliffwalk", "LE", "esl", six, "lower"), Claim(5, "cliffwalk", "TS", "eql", six, "lower"),
            Claim(5, "mountaincar", "LE", "esl", six, "lower"),
            Claim(5, "mountaincar", "success", "esl", six, "higher"),
            Claim(5, "cartpole", "trials", "sa-q", tuple(T5.paper), "lower")]
    return out


def cells(ctx, cell_for=None):
    cell_for = cell_for or (lambda task, m: ctx.cell(task, m))
    out = []
    for c in claims():
        for m in (c.a, *(c.b if isinstance(c.b, tuple) else (c.b,))):
            out.append(cell_for(c.task, m))
    out.append(cell_for("cliffwalk", "bq-q"))
    return out


def evaluate(ctx, store, cell_for=None) -> list[dict]:
    cell_for = cell_for or (lambda task, m: ctx.cell(task, m))
    results = []
    for c in claims():
        values = lambda m: store.metric(cell_for(c.task, m), c.metric)  # noqa: E731
        b = c.b
        if isinstance(b, tuple):  # the best of the others, by our means
            others = [m for m in b if m != c.a]
            key = (lambda m: -np.nanmean(values(m))) if c.direction == "higher" else (lambda m: np.nanmean(values(m)))
            b = min(others, key=key)
        pa = dict(paper_value(c.a, c.metric)).get(c.task)
        pb = dict(paper_value(b, c.metric)).get(c.task)
        paper_effect = pa - pb if pa is not None and pb is not None else None
        r = compare(values(c.a), values(b), c.direction, paper_effect)
        results.append({"group": c.group, "claim": c.text(b), "paper_effect": paper_effect, **r})
    ts = store.metric(cell_for("cliffwalk", "bq-q"), "TS")
    share = float(np.mean(ts == 397))
    lo, hi = bootstrap_ci((ts == 397).astype(float))
    verdict = "replicated" if share == 1.0 else "not replicated" if hi < 1.0 else "inconclusive"
    results.append({"group": 2, "claim": "cliffwalk: bq-q reaches the optimal TS 397 in every run",
                    "paper_effect": None, "effect": share, "ci": (lo, hi), "p": float("nan"), "verdict": verdict,
                    "n": (ts.size, 0)})
    return results


def table(results) -> str:
    lines = ["| # | claim | paper effect | our effect [95% CI] | p (Mann-Whitney) | verdict |", "|---|---|---|---|---|---|"]
    for r in results:
        ci = r["ci"]
        lines.append(f"| {r['group']} | {r['claim']} | {fmt(r['paper_effect'])} | {fmt(r['effect'])} "
                     f"[{fmt(ci[0])}, {fmt(ci[1])}] | {fmt(r['p'], 3)} | **{r['verdict']}** |")
    return "\n".join(lines)


def report(ctx, store) -> tuple[str, list[dict]]:
    results = evaluate(ctx, store)
    write_csv(ctx.out / "claims.csv", [{**r, "ci": list(r["ci"]), "n": list(r["n"])} for r in results])
    counts = {v: sum(r["verdict"] == v for r in results) for v in ("replicated", "not replicated", "inconclusive")}
    head = ("### The paper's claims\n\nEffect = our mean(A) - mean(B) (for the BQQ claim: the share of runs at "
            "TS 397). Verdict rule in `analysis/stats.py`: replicated if p < 0.05 in the claimed direction; not "
            "replicated if p < 0.05 the other way, or if the CI holds 0 and excludes the paper's own effect; else "
            "inconclusive. "
            f"Totals: {counts}. `claims.csv`.\n\n")
    return head + table(results) + "\n", results


def across_physics(contexts, store) -> str:
    """Each claim's verdict under every physics, side by side (the cliff walk has none)."""
    results = {ctx.physics: evaluate(ctx, store) for ctx in contexts}
    names = list(results)
    lines = ["## The claims across physics\n", "Same seeds and run counts under each physics; `mujoco` is "
             "`equations` to rounding (identical runs until rounding separates them, see the README), "
             "`mujoco-native` integrates differently.\n",
             "| claim | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for i, r in enumerate(results[names[0]]):
        cells = []
        for n in names:
            x = results[n][i]
            other = x["claim"].split(" than ")[-1]
            vs = f", vs {other}" if x["claim"] != r["claim"] else ""  # the "best other" may differ by physics
            cells.append(f"{x['verdict']} ({fmt(x['effect'])}{vs})")
        lines.append(f"| {r['claim']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
