"""Do the paper's backward-Q claims survive real physics? ``python -m analysis.robustness``.

Every backward-Q claim of Tables 4 and 6 (the mountain car: each ``bq-`` method against
its base on LE, TLE and success; the cart-pole: on trials) is re-tested on every physics
variant of its task (``bqlmj.variants``: friction, finer integration, masses and lengths
+-20 %, randomized parameters, force and observation noise; rolling resistance and a
heavier car) under MuJoCo's own stepping (``--physics mujoco-native``; with ``mujoco`` the
mj_step-only variants are left out), the calibrated preset, and the same seeds and run
counts as the base model. Table 2's claims (cliff walking) have no physics: no variant
applies to them. Per variant, a task's claims are Holm-adjusted as one family, as in
REPRODUCTION.md. Also measured: how far the finer integrations drift from the paper's
Euler, per step and per trial.

Writes robustness.md, robustness.csv, drift.csv and robustness_<task>.png into ``--out``;
every finished run is journaled (``--resume``). ``--quick``: a few runs and small budgets,
every verdict ``smoke`` (for tests).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from numba import njit

from analysis import claims
from analysis.common import (
    PAPER_RUNS,
    Context,
    Store,
    atomic,
    check_session,
    fmt,
    open_store,
    session_arguments,
    write_csv,
)
from bqlmj import tasks
from bqlmj.executor import Executor
from bqlmj.tasks import cartpole

TASKS = ("mountaincar", "cartpole")
GROUPS = {"mountaincar": 3, "cartpole": 4}  # claims.py's groups of Tables 4 and 6
CODE = {"replicated": "R", "not replicated": "N", "inconclusive": "I", "not testable here": "T", claims.SMOKE: "S"}


def task_claims(task: str) -> list:
    return [c for c in claims.claims() if c.task == task and c.group == GROUPS[task]]


def variant_names(task: str, physics: str) -> list[str]:
    """ "" (the base model) and every variant of the task that runs under ``physics``."""
    spec = tasks.get(task)
    return [""] + [n for n, v in spec.variants.items() if physics == "mujoco-native" or not v.native_only]


def cell_for(ctx: Context, variant: str):
    ctx = replace(ctx, variant=variant)
    return lambda task, m, **over: ctx.cell(task, m, **over)


def cells(ctx: Context, task: str, variant: str) -> list:
    fn = cell_for(ctx, variant)
    out = []
    for c in task_claims(task):
        out += [fn(task, c.a, **c.a_over), fn(task, c.b)]
    return out


def evaluate(ctx: Context, store: Store) -> dict:
    """(task, variant) -> the task's claims compared on that variant (one Holm family)."""
    return {
        (t, v): claims.compare_all(task_claims(t), store, cell_for(ctx, v))
        for t in TASKS
        for v in variant_names(t, ctx.physics)
    }


def label(task: str, variant: str) -> str:
    return variant or "base"


# --- drift of the integrations (cart-pole) ------------------------------------------------------


@njit(cache=True)
def ode_step(state, action, p, n):
    """The reference: Eqs. (14), (16) as an ODE, integrated by classical RK4 in n sub-steps
    of the 0.02 s control step (``cartpole.accelerations``, the force held)."""
    h = p[cartpole.DT] / n
    force = p[cartpole.F0 + action]
    s = state.copy()
    k = np.empty((4, 4))
    for _ in range(n):
        for j in range(4):
            y = s.copy()
            if j > 0:
                w = 0.5 * h if j < 3 else h
                for i in range(4):
                    y[i] = s[i] + w * k[j - 1, i]
            xa, ta = cartpole.accelerations(y[2], y[3], force, p)
            k[j, 0], k[j, 1], k[j, 2], k[j, 3] = y[1], xa, y[3], ta
        for i in range(4):
            s[i] += h / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    state[:] = s
    return cartpole.reward_of(cartpole.failure_code(state, p), p)


def integrators() -> dict:
    """name -> (step(state, action) -> terminated), for the drift table."""
    from bqlmj.tasks import backend

    p = cartpole.CartPoleParams().as_array()

    def native(variant: str):
        b = backend("cartpole", "mujoco-native", cartpole.CartPoleParams(), integrator="semi-implicit", variant=variant)
        return lambda s, a: b.step_fn(s, a, b.p)[1]

    return {
        "explicit Euler (Eqs. 13-16, the paper)": lambda s, a: cartpole.step(s, a, p)[1],
        "semi-implicit Euler (mj_step, the base)": native(""),
        "substeps-10": native("substeps-10"),
        "rk4": native("rk4"),
        "reference: RK4, 200 sub-steps": lambda s, a: ode_step(s, a, p, 200)[1],
    }


def drift(quick: bool, seed: int = 0) -> list[dict]:
    """Per step: |delta theta| and |delta x| after one control step from random states within
    the failure bounds, against the paper's Euler and against the RK4 reference. Per trial:
    from the same start with the same random actions (at most 1000 steps), the step each
    integration fails at: the share of trials that fail at another step than the paper's
    Euler's and the reference's, and the mean failure step."""
    rng = np.random.default_rng(seed)
    n_states, n_trials = (200, 20) if quick else (5000, 500)
    lim = cartpole.CartPoleParams()
    states = np.c_[
        rng.uniform(-lim.x_limit, lim.x_limit, n_states),
        rng.uniform(-2, 2, n_states),
        rng.uniform(-lim.theta_limit, lim.theta_limit, n_states),
        rng.uniform(-2, 2, n_states),
    ]
    actions = rng.integers(0, cartpole.N_ACTIONS, n_states)
    steps = integrators()
    after = {}
    for name, step in steps.items():
        out = states.copy()
        for i in range(n_states):
            step(out[i], int(actions[i]))
        after[name] = out
    paper, ref = next(iter(steps)), list(steps)[-1]
    starts = np.zeros((n_trials, 4))
    for s in starts:
        cartpole.reset(rng, s)
    plans = rng.integers(0, cartpole.N_ACTIONS, (n_trials, 1000))
    fails = {}
    for name, step in steps.items():
        fails[name] = np.full(n_trials, 1000)
        for k in range(n_trials):
            s = starts[k].copy()
            for t in range(1000):
                if step(s, int(plans[k, t])):
                    fails[name][k] = t
                    break
    rows = []
    for name in steps:
        row = {"integration": name}
        for other in (paper, ref):
            d = np.abs(after[name] - after[other])
            tag = "paper" if other == paper else "ref"
            row[f"step_dtheta_{tag}_median"] = float(np.median(d[:, 2]))
            row[f"step_dtheta_{tag}_max"] = float(d[:, 2].max())
            row[f"step_dx_{tag}_max"] = float(d[:, 0].max())
        row["trial_fail_differs_from_ref"] = float(np.mean(fails[name] != fails[ref]))
        row["trial_fail_differs_from_paper"] = float(np.mean(fails[name] != fails[paper]))
        row["trial_mean_fail_step"] = float(fails[name].mean())
        rows.append(row)
    return rows


# --- the report -------------------------------------------------------------------------------


def matrix(task: str, results: dict, names: list[str], smoke: bool) -> str:
    """Claims x variants: verdict code and the Hodges-Lehmann shift [95% CI]."""
    spec = tasks.get(task)
    base = results[(task, "")]
    lines = ["| claim | " + " | ".join(label(task, v) for v in names) + " |", "|---|" + "---|" * len(names)]
    for i, r in enumerate(base):
        row = []
        for v in names:
            x = results[(task, v)][i]
            code = CODE[claims.SMOKE if smoke else x["verdict"]]
            row.append(f"**{code}** {fmt(x['effect'], 3)} [{fmt(x['ci'][0], 3)}, {fmt(x['ci'][1], 3)}]")
        lines.append(f"| {r['claim'].removeprefix(task + ': ')} | " + " | ".join(row) + " |")
    what = "; ".join(f"`{n}`: {spec.variants[n].title}" for n in names if n)
    return "\n".join(lines) + f"\n\nVariants: {what}.\n"


def summary(task: str, results: dict, names: list[str], smoke: bool) -> list[str]:
    """One line per claim: its verdict and shift on the base model, on how many variants the
    shift points the paper's way (and its 95% interval excludes 0 that way), and the
    variants whose verdict differs from the base's."""
    out = []
    for i, (c, r) in enumerate(zip(task_claims(task), results[(task, "")])):
        if smoke:
            out.append(f"- {r['claim']}: {claims.SMOKE}")
            continue
        sign = -1.0 if c.direction == "lower" else 1.0
        rows = [results[(task, v)][i] for v in names[1:]]
        way = sum(sign * x["effect"] > 0 for x in rows)
        sure = sum(sign * x["ci"][0] > 0 if sign > 0 else sign * x["ci"][1] > 0 for x in rows)
        changed = [f"`{v}` ({x['verdict']})" for v, x in zip(names[1:], rows) if x["verdict"] != r["verdict"]]
        tail = "the verdict is the same on every variant" if not changed else "it differs on " + ", ".join(changed)
        z, p = pooled(rows, sign)
        out.append(
            f"- {r['claim']}: **{r['verdict']}** on the base model (shift {fmt(r['effect'], 3)} "
            f"[{fmt(r['ci'][0], 3)}, {fmt(r['ci'][1], 3)}]); on the {len(rows)} variants the shift points the "
            f"paper's way on {way}, with its interval clear of 0 on {sure}; pooled over them Z = {fmt(z, 3)}, "
            f"one-sided p = {fmt(p, 2)} ({CAVEAT}); {tail}."
        )
    return out


CAVEAT = "a summary, not a test: the variants share their learners' seeds, so they are not independent"
POWER_START, POWER_END = "<!-- power:start -->", "<!-- power:end -->"


def power_section(rows: list[dict], plan) -> str:
    """Each cell's power and minimal detectable effect (raw units) under the plan's alpha and
    power, Bonferroni over the task's claims on a variant, from its 95% Hodges-Lehmann interval:
    se = width / (2 * 1.96), MDE = (z_(alpha/2m) + z_power) se, power against the paper's mean
    difference Phi(|paper| / se - z). An approximation from the committed intervals."""
    from scipy.stats import norm

    paper = {c.text(): c.paper_effect for c in plan.claims if c.family in ("table4", "table6")}
    out = [
        POWER_START,
        "## Power and minimal detectable effect per cell\n",
        f"Under the plan (`analysis/plan.toml`, sha256 `{plan.sha256[:16]}…`): alpha {plan.test['alpha']} "
        f"Bonferroni over the task's claims on each variant, power {plan.test['power']}, from each cell's 95% "
        "interval (se = width / 3.92): an approximation, since these runs were made before the plan. "
        "MDE: the least shift (raw units) these runs detect with that power; power: against the paper's "
        "mean difference. `n/a`: a zero-width interval (both at a bound).\n",
        "| task | variant | claim | paper | MDE | power |",
        "|---|---|---|---|---|---|",
    ]
    for task in TASKS:
        mine = [r for r in rows if r["task"] == task]
        m = len(task_claims(task))
        z = norm.ppf(1 - plan.test["alpha"] / (2 * m))
        for r in mine:
            se = (float(r["ci_high"]) - float(r["ci_low"])) / (2 * 1.96)
            pe = paper.get(r["claim"])
            ok = se > 0 and math.isfinite(se)
            mde = (z + norm.ppf(plan.test["power"])) * se if ok else float("nan")
            pw = float(norm.cdf(abs(pe) / se - z)) if ok and pe is not None else float("nan")
            out.append(f"| {task} | {r['variant']} | {r['claim']} | {fmt(pe)} | {fmt(mde, 3)} | {fmt(pw, 2)} |")
    return "\n".join(out + ["", POWER_END])


def pooled(rows: list[dict], sign: float) -> tuple[float, float]:
    """Stouffer's combination of the variants' one-sided Mann-Whitney p-values in the claim's
    direction: Z = sum(z_i) / sqrt(k). The variants' runs share their learners' seeds, so
    they are not independent samples: read p as a summary, not a test of its own."""
    from scipy.stats import norm

    zs = []
    for x in rows:
        if not np.isfinite(x["p"]) or x["verdict"] == "not testable here":  # both at a bound: no evidence
            continue
        toward = sign * x["effect"] > 0 or (x["effect"] == 0 and sign * x["mean_diff"] > 0)
        one = x["p"] / 2 if toward else 1 - x["p"] / 2
        zs.append(float(norm.isf(min(max(one, 1e-300), 1 - 1e-16))))
    if not zs:
        return float("nan"), float("nan")
    z = sum(zs) / math.sqrt(len(zs))
    return z, float(norm.sf(z))


def figure(task: str, results: dict, names: list[str], path: Path) -> None:
    """Each claim's shift (with its 95% CI) against the perturbation's size, one panel per axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = tasks.get(task)
    axes = list(dict.fromkeys(spec.variants[v].axis for v in names if v))
    main = tasks.get(task).metrics[0]  # LE for the mountain car, trials for the cart-pole
    picked = [i for i, c in enumerate(task_claims(task)) if c.metric == main]
    cols = min(4, len(axes))
    rows = -(-len(axes) // cols)
    fig, panels = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.0 * rows), sharey=True, squeeze=False)
    for ax in panels.flat[len(axes) :]:
        ax.set_visible(False)
    for ax, axis in zip(panels.flat, axes):
        vs = [""] + [v for v in names if v and spec.variants[v].axis == axis]
        sizes = [0.0] + [spec.variants[v].size for v in vs[1:]]
        for j, i in enumerate(picked):
            eff = np.array([results[(task, v)][i]["effect"] for v in vs], dtype=float)
            lo = np.array([results[(task, v)][i]["ci"][0] for v in vs], dtype=float)
            hi = np.array([results[(task, v)][i]["ci"][1] for v in vs], dtype=float)
            order = np.argsort(sizes)
            x = np.array(sizes)[order] + 0.01 * (j - len(picked) / 2) * (max(sizes) - min(sizes) or 1)
            ax.errorbar(
                x,
                eff[order],
                yerr=[eff[order] - lo[order], hi[order] - eff[order]],
                marker="o",
                ms=3,
                capsize=2,
                label=task_claims(task)[i].a,
            )
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(axis, fontsize=9)
        ax.set_xticks(sizes, ["paper's"] + vs[1:], fontsize=7, rotation=20)
    for row in panels:
        row[0].set_ylabel(f"shift of {main} [95% CI]\nbq- minus its base", fontsize=8)
    panels.flat[0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cost(ctx: Context, store: Store, workers: int) -> str:
    """Per task and variant: runs, mean seconds per run, their sum; and the full grid's cost
    (from the runs' own times, so a report regenerated from the journal keeps them)."""
    lines = [
        "| task | variant | runs | mean s / run | core-s | full grid at the paper's run counts, core-s |",
        "|---|---|---|---|---|---|",
    ]
    total = 0.0
    for t in TASKS:
        for v in variant_names(t, ctx.physics):
            cs = list(dict.fromkeys(cells(ctx, t, v)))
            times = np.array([r["time_s"] for c in cs for r in store.rows(c)])
            full = times.mean() * PAPER_RUNS[t] * len(cs)
            total += full
            lines.append(
                f"| {t} | {label(t, v)} | {times.size} | {fmt(times.mean(), 3)} | {times.sum():.0f} | {full:.0f} |"
            )
    return (
        "\n".join(lines) + f"\n\nThe full grid at the paper's run counts (100 mountain car, 50 cart-pole runs "
        f"per cell): about **{total:.0f} core-seconds, {total / workers / 3600:.1f} h on {workers} workers** "
        "of this machine (mean time per run here times the paper's runs; run time grows with the trials a "
        "run needs).\n"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.robustness", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--physics",
        choices=("mujoco-native", "mujoco"),
        default="mujoco-native",
        help="the MuJoCo physics the variants run on (default: %(default)s)",
    )
    session_arguments(ap, "robustness")
    ap.add_argument(
        "--runs",
        nargs="*",
        default=[],
        metavar="TASK=N",
        help="runs per cell for a task, over --runs-fraction (e.g. mountaincar=100)",
    )
    args = ap.parse_args(argv)
    try:
        task_runs = tuple((t, int(n)) for t, n in (item.split("=") for item in args.runs))
        ok = all(t in TASKS and 2 <= n <= 10_000 for t, n in task_runs)
    except ValueError:
        ok = False
    if not ok:
        print(
            f"analysis.robustness: error: --runs takes TASK=N, TASK one of {', '.join(TASKS)} and N in 2..10000",
            file=sys.stderr,
        )
        return 2
    if not check_session(args, "analysis.robustness"):
        return 2
    ctx = Context(
        physics=args.physics,
        quick=args.quick,
        workers=args.workers,
        out=args.out,
        seed=args.seed,
        executor=args.executor,
        ray_address=args.ray_address,
        runs_fraction=args.runs_fraction,
        preset=args.preset,
        task_runs=task_runs,
    )
    store = open_store(ctx, args)
    t0 = time.perf_counter()
    try:
        with Executor(args.workers, args.executor, args.ray_address) as store.executor:
            for t in TASKS:
                for v in variant_names(t, ctx.physics):
                    store.ensure(cells(ctx, t, v), label=f"{t} {label(t, v)}")
    except KeyboardInterrupt:
        print(
            f"analysis.robustness: interrupted; {len(store.results)} finished runs are in {store.journal}; "
            "continue with the same options and --resume",
            file=sys.stderr,
        )
        return 130
    results = evaluate(ctx, store)
    drifts = drift(args.quick, args.seed)
    wall = time.perf_counter() - t0
    write(args, argv, ctx, store, results, drifts, wall)
    print(f"report: {args.out / 'robustness.md'} ({wall:.0f} s)")
    return 0


def write(args, argv, ctx, store, results, drifts, wall) -> None:
    rows = [
        {
            "task": t,
            "variant": label(t, v),
            **{k: r[k] for k in ("claim", "effect", "mean_diff", "p", "p_holm", "verdict")},
            "ci_low": r["ci"][0],
            "ci_high": r["ci"][1],
            "runs": r["n"][0],
        }
        for (t, v), rs in results.items()
        for r in rs
    ]
    write_csv(args.out / "robustness.csv", rows)
    write_csv(args.out / "drift.csv", drifts)
    runs = {t: ctx.runs(t) for t in TASKS}
    head = [
        "# Do the backward-Q claims survive real physics?\n",
        *(
            [
                f"**Smoke test (`--quick`): a few runs per cell and small budgets. It shows that every variant and "
                f"claim runs end to end; it is not evidence, and every verdict reads `{claims.SMOKE}`.**\n"
            ]
            if args.quick
            else []
        ),
        f"Command: `python -m analysis.robustness {' '.join(argv if argv is not None else sys.argv[1:])}`  ",
        f"Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; machine: {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; workers {args.workers}; wall time "
        f"{wall:.0f} s ({store.wall:.0f} s running {len(store.results) - store.resumed} runs"
        f"{f', {store.resumed} more from the journal' if store.resumed else ''}); load average before: "
        f"{os.getloadavg()[0]:.2f}.  ",
        f"Physics `{ctx.physics}`; preset `{ctx.preset}`; runs per cell: {runs} (the paper's: "
        f"{PAPER_RUNS['mountaincar']} and {PAPER_RUNS['cartpole']}); seed {ctx.seed}, run k of every cell uses "
        "SeedSequence(seed, spawn_key=(k,)) on every variant, so a variant's runs pair with the base's.\n",
        "Effect: the Hodges-Lehmann shift of the `bq-` method against its base (negative: fewer steps or "
        "trials), its 95% interval; verdict codes **R** replicated, **N** not replicated, **I** inconclusive, "
        "**T** not testable here (both at a bound), by the rule of `analysis/stats.py`, Holm-adjusted over "
        "the task's claims on each variant. Table 2's claims (cliff walking) have no physics, so no variant "
        "applies to them: their verdicts are those of REPRODUCTION.md.\n",
    ]
    parts = []
    for t in TASKS:
        names = variant_names(t, ctx.physics)
        figure(t, results, names, args.out / f"robustness_{t}.png")
        parts += [
            f"## {tasks.get(t).title}: Table {4 if t == 'mountaincar' else 6}'s claims\n",
            "\n".join(summary(t, results, names, args.quick)) + "\n",
            matrix(t, results, names, args.quick),
            f"![effect against perturbation size](robustness_{t}.png)\n",
        ]
    dr = [
        "## How far the finer integrations drift from the paper's Euler (cart-pole)\n",
        "Per step: from random states within the failure bounds (|x| <= 2.4 m, |theta| <= 12 deg, velocities "
        "in [-2, 2]) and a random action, |delta theta| (rad) after one 0.02 s step against the paper's explicit "
        "Euler and against the reference (Eqs. 14, 16 as an ODE, RK4 with 200 sub-steps). Per trial: from "
        "the same start with the same random actions, the share of trials whose failure step differs. "
        "`drift.csv`.\n",
        "| integration | per step vs paper: median, max | per step vs reference: median, max | trials failing "
        "at another step than the paper's / the reference's | mean failure step |",
        "|---|---|---|---|---|",
    ]
    for r in drifts:
        dr.append(
            f"| {r['integration']} | {fmt(r['step_dtheta_paper_median'], 3)}, {fmt(r['step_dtheta_paper_max'], 3)}"
            f" | {fmt(r['step_dtheta_ref_median'], 3)}, {fmt(r['step_dtheta_ref_max'], 3)} | "
            f"{fmt(r['trial_fail_differs_from_paper'], 3)} / {fmt(r['trial_fail_differs_from_ref'], 3)} | "
            f"{fmt(r['trial_mean_fail_step'], 4)} |"
        )
    cost_text = ["## Cost\n", cost(ctx, store, args.workers)]
    from analysis.plan import load as load_plan

    power = [
        power_section([{**r, "ci_low": str(r["ci_low"]), "ci_high": str(r["ci_high"])} for r in rows], load_plan()),
        "",
    ]
    atomic(args.out / "robustness.md", "\n".join(head + parts + power + dr + [""] + cost_text))


if __name__ == "__main__":
    sys.exit(main())
