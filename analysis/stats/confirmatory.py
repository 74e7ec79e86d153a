"""The confirmatory rule of the plan (``analysis/plan.toml``, version 3): effects on the baseline's
gap, the paper's effect with its own error, sized verdicts, and repeated intervals at interim looks.

Arrays in, numbers and dicts out; no I/O and no knowledge of the experiment.

**The effect.** A claim "A is better than B" in a metric whose best attainable value is ``best``
(TS 397, P 13, success 1, the rest 0) is measured on the scale of B's gap to that value:

    e = -(mean A - mean B) / (mean B - best) = 1 - (mean A - best) / (mean B - best)

the share of B's gap that A closes (0: none, 1: all of it, < 0: A is worse; never above 1). The
paper's e_p comes from its own means, and carries their sampling error: by the delta method on
the ratio of two independent means, ``paper_se`` from its Std. and run counts (where it prints
no Std., the plan's declared proxy).

**The intervals**, at level 1 - alpha/m (Bonferroni over the claim's family of m tests): ours,
[lo, hi] = e +- z sd (sd: bootstrap, A's and B's runs resampled independently; hi capped at 1,
e's upper bound), and that of the difference from the paper's, [d_lo, d_hi] = (e - e_p) +- z
sqrt(sd^2 + se_p^2). At an interim look z is that look's O'Brien-Fleming value (``obf_bounds``):
the intervals are then repeated confidence intervals, whose coverage holds jointly over every
look, so a claim decided at a look keeps its family's error rate and stops drawing runs.

**The verdicts**, in this order:

    not testable here  >= at_bound of both samples sit at one bound (no method can be seen to beat the other)
    reversed           hi < 0
    larger             lo > 0 and d_lo > 0          (an effect, more than the paper's)
    smaller            lo > 0 and d_hi < 0          (an effect, less than the paper's)
    replicated         lo > 0, d_lo <= 0 <= d_hi    (an effect, consistent with the paper's)
    no effect          -margin <= lo, hi <= margin  (ours is none; the paper's is or is not, see below)
    smaller            d_hi < 0                     (no effect shown, and the paper's size ruled out)
    inconclusive       otherwise

A claim whose paper's effect lies inside the no-effect margin (|e_p| < margin) is flagged
(``paper_small``): by the plan's own scale the paper's result reads "no effect".

**"Always"** (every run of A at the best value): the share of A's runs there, its exact
(Clopper-Pearson) interval at 1 - alpha/m, and Fisher's exact test against the paper's own
count (100 of 100): replicated when the two shares are consistent, smaller when ours is below.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import brentq
from scipy.stats import beta, fisher_exact, norm

N_BOOT = 2000
AT_BOUND = 0.9  # share of each arm's runs at one bound that makes a claim "not testable here"
SIZED_VERDICTS = ("replicated", "larger", "smaller", "no effect", "reversed", "inconclusive", "not testable here")
DECIDED = ("replicated", "larger", "smaller", "no effect", "reversed")


def gap_effect(a, b, best: float) -> float:
    """e = -(mean a - mean b) / (mean b - best): the share of b's gap to ``best`` that a closes."""
    gap = np.mean(b) - best
    return float(-(np.mean(a) - np.mean(b)) / gap) if gap != 0 else math.nan


def boot_sd(a, b, best: float, n: int = N_BOOT, seed: int = 0) -> float:
    """Bootstrap sd of ``gap_effect`` (a and b resampled independently, in chunks)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    rng = np.random.default_rng(seed)
    out = []
    for size in [500] * (n // 500) + ([n % 500] if n % 500 else []):
        ma = a[rng.integers(0, a.size, (size, a.size))].mean(1)
        mb = b[rng.integers(0, b.size, (size, b.size))].mean(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            out.append(-(ma - mb) / (mb - best))
    e = np.concatenate(out)
    e = e[np.isfinite(e)]
    return float(np.std(e, ddof=1)) if e.size > 1 else math.nan


def delta_sd(a, b, best: float) -> float:
    """The delta method's sd of ``gap_effect`` (``gap_se`` at each arm's own sd and runs): a closed
    form, the same for every resampling seed (plan v4's deciding sd)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    gap = float(np.mean(b)) - best
    if a.size < 2 or b.size < 2 or gap == 0:
        return math.nan
    e = gap_effect(a, b, best)
    return gap_se(float(np.std(a, ddof=1)), float(np.std(b, ddof=1)), gap, e, a.size, b.size)


def effect_sd(a, b, best: float, method: str, n_boot: int = N_BOOT, seed: int = 0) -> float:
    """The sd of e by the plan's ``[test] sd``: "delta" (v4, ``delta_sd``) or "bootstrap" (v1-v3)."""
    return delta_sd(a, b, best) if method == "delta" else boot_sd(a, b, best, n_boot, seed)


def sd_rel_error(n: int, n_boot: int | None = None) -> float:
    """The relative standard error of an estimated sd: its sampling error at the fewest runs n of a
    claim (normal theory, 1 / sqrt(2 (n - 1))) and, for a bootstrap of n_boot draws, the Monte Carlo
    error of the draws' sd (1 / sqrt(2 (n_boot - 1))), in quadrature."""
    var = 1 / (2 * (n - 1)) if n > 1 else math.inf
    if n_boot:
        var += 1 / (2 * (n_boot - 1))
    return math.sqrt(var)


def boundary_distance(decide, limits: dict, sds: dict, thresholds: dict) -> float:
    """The verdict's distance to its nearest boundary, in units of the sd of the limit that would
    cross it: over every limit and every threshold it is compared with, |limit - threshold| / sd
    where moving that limit alone just across the threshold changes ``decide(**limits)``; inf
    when no single move does. A verdict of NaN limits is at distance NaN."""
    if not all(np.isfinite(v) for v in limits.values()):
        return math.nan
    verdict, best = decide(**limits), math.inf
    for name, x in limits.items():
        for t in thresholds.get(name, ()):
            step = 1e-9 * max(1.0, abs(t))
            moved = {**limits, name: t - step if x > t else t + step}
            if decide(**moved) != verdict and sds[name] > 0:
                best = min(best, abs(x - t) / sds[name])
    return best


def z_of(alpha: float, m: int) -> float:
    """The two-sided Bonferroni critical value for a family of m tests."""
    return float(norm.ppf(1 - alpha / (2 * max(m, 1))))


def gap_se(sd_a: float, sd_b: float, gap_b: float, e: float, n: int, n_b: int | None = None) -> float:
    """Normal-theory sd of e at n runs of A and n_b (default n) of B: the delta method on
    R = 1 - e = (mean a - best) / (mean b - best), a ratio of two independent means."""
    n_b = n if n_b is None else n_b
    return math.sqrt(sd_a**2 / n + (1 - e) ** 2 * sd_b**2 / n_b) / abs(gap_b)


def paper_effect(paper_a: float, paper_b: float, best: float) -> float:
    return -(paper_a - paper_b) / (paper_b - best) if paper_b != best else math.nan


def paper_se(paper_a: float, paper_b: float, best: float, sd_a: float, sd_b: float, n: int) -> float:
    """The standard error of the paper's e from its means, their Std. and its n runs per arm."""
    e = paper_effect(paper_a, paper_b, best)
    if not (np.isfinite(e) and np.isfinite(sd_a) and np.isfinite(sd_b)):
        return math.nan
    return gap_se(sd_a, sd_b, paper_b - best, e, n)


def sized_verdict(lo: float, hi: float, d_lo: float, d_hi: float, margin: float) -> str:
    """The verdict of our interval [lo, hi] and that of our difference from the paper's e,
    [d_lo, d_hi] (NaN when the paper gives no e), in the order of the module's docstring."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "inconclusive"
    paper = np.isfinite(d_lo) and np.isfinite(d_hi)
    if hi < 0:
        return "reversed"
    if lo > 0:
        if paper and d_lo > 0:
            return "larger"
        if paper and d_hi < 0:
            return "smaller"
        return "replicated"
    if -margin <= lo and hi <= margin:
        return "no effect"
    if paper and d_hi < 0:
        return "smaller"
    return "inconclusive"


def sized_distance(lo, hi, d_lo, d_hi, sd: float, sd_d: float, margin: float) -> float:
    """``boundary_distance`` of ``sized_verdict``: lo and hi against 0 and +-margin (in units of our
    sd), d_lo and d_hi against 0 (in units of the difference's sd)."""
    limits = {"lo": lo, "hi": hi}
    sds = {"lo": sd, "hi": sd, "d_lo": sd_d, "d_hi": sd_d}
    if np.isfinite(d_lo) and np.isfinite(d_hi):
        limits |= {"d_lo": d_lo, "d_hi": d_hi}

    def decide(lo, hi, d_lo=math.nan, d_hi=math.nan):
        return sized_verdict(lo, hi, d_lo, d_hi, margin)

    edges = (0.0, -margin, margin)
    return boundary_distance(decide, limits, sds, {"lo": edges, "hi": edges, "d_lo": (0.0,), "d_hi": (0.0,)})


def decide_shift(
    a,
    b,
    best: float,
    paper: float | None,
    alpha: float,
    m: int,
    margin: float,
    bounds: tuple = (),
    at: float = AT_BOUND,
    n_boot: int = N_BOOT,
    seed: int = 0,
    paper_sd: float = 0.0,
    z: float | None = None,
    sd_method: str = "bootstrap",
    knife_edge: float | None = None,
) -> dict:
    """The sized comparison of one claim: e, its interval, the interval of its difference from
    the paper's e (whose standard error is ``paper_sd``), the verdict. ``z``: the critical value
    (default 1 - alpha/m's; an interim look's O'Brien-Fleming value). ``bounds``: values the metric
    cannot pass (its best first); at one of them in >= ``at`` of both samples, not testable here.
    ``sd_method``: the plan's ``[test] sd`` ("delta" or "bootstrap"). ``distance``: the verdict's
    distance to its nearest boundary in sd units (``sized_distance``); with ``knife_edge`` (plan v4)
    a decided verdict nearer than knife_edge * z * ``sd_rel_error`` is flagged ``knife_edge``: an
    sd estimated within its own error could put it across."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    nan = (int(np.sum(~np.isfinite(a))), int(np.sum(~np.isfinite(b))))
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    z = z_of(alpha, m) if z is None else z
    has_paper = paper is not None and np.isfinite(paper)
    out = {
        "n": (a.size, b.size),
        "nan": nan,
        "paper_effect": paper,
        "paper_sd": paper_sd if has_paper else math.nan,
        "paper_small": bool(has_paper and abs(paper) < margin),
        "effect": math.nan,
        "sd": math.nan,
        "ci": (math.nan, math.nan),
        "diff_ci": (math.nan, math.nan),
        "z": z,
        "bound": None,
        "mean_diff": float(a.mean() - b.mean()) if a.size and b.size else math.nan,
        "distance": math.nan,
        "knife_edge": False,
    }
    if a.size < 2 or b.size < 2:
        return {**out, "verdict": "inconclusive"}
    out["bound"] = bound = next((v for v in (best, *bounds) if np.mean(a == v) >= at and np.mean(b == v) >= at), None)
    if bound is not None or np.mean(b) == best:
        return {**out, "bound": best if bound is None else bound, "verdict": "not testable here"}
    e = gap_effect(a, b, best)
    sd = effect_sd(a, b, best, sd_method, n_boot, seed)
    lo, hi = e - z * sd, min(1.0, e + z * sd)
    d_lo = d_hi = sd_d = math.nan
    if has_paper:
        sd_d = math.sqrt(sd**2 + (paper_sd if np.isfinite(paper_sd) else 0.0) ** 2)
        d_lo, d_hi = e - paper - z * sd_d, e - paper + z * sd_d
    verdict = sized_verdict(lo, hi, d_lo, d_hi, margin)
    distance = sized_distance(lo, hi, d_lo, d_hi, sd, sd_d, margin)
    edge = knife_edge_of(verdict, distance, z, min(a.size, b.size), sd_method, n_boot, knife_edge)
    return {
        **out,
        "effect": e,
        "sd": sd,
        "ci": (lo, hi),
        "diff_ci": (d_lo, d_hi),
        "distance": distance,
        "knife_edge": edge,
        "verdict": verdict,
    }


def knife_edge_of(verdict, distance, z, n, sd_method, n_boot, knife_edge) -> bool:
    """Whether a decided verdict lies within ``knife_edge`` * z * ``sd_rel_error`` sds of a boundary
    (False when the plan sets no ``knife_edge``, as v1-v3 did not)."""
    if knife_edge is None or verdict not in DECIDED + ("unchanged", "weakened", "vanished", "strengthened"):
        return False
    rel = sd_rel_error(n, None if sd_method == "delta" else n_boot)
    return bool(np.isfinite(distance) and distance < knife_edge * z * rel)


def clopper_pearson(k: int, n: int, level: float) -> tuple[float, float]:
    """The exact two-sided interval of a binomial share k/n at ``level``."""
    a = 1 - level
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def decide_always(k_a: int, n_a: int, paper_k: int, paper_n: int, alpha: float, m: int) -> dict:
    """ "A is at the best value in every run": our share k_a/n_a with its Clopper-Pearson interval
    at 1 - alpha/m, and Fisher's exact test of it against the paper's paper_k/paper_n."""
    p = float(fisher_exact([[k_a, n_a - k_a], [paper_k, paper_n - paper_k]]).pvalue)
    share = k_a / n_a if n_a else math.nan
    level = 1 - alpha / max(m, 1)
    verdict = "replicated" if p >= alpha / max(m, 1) else ("smaller" if share < paper_k / paper_n else "larger")
    return {"effect": share, "ci": clopper_pearson(k_a, n_a, level), "p": p, "n": (n_a, paper_n), "verdict": verdict}


@functools.lru_cache(maxsize=64)  # ~1 s each; a report asks for a family's bounds once per claim and look
def obf_bounds(alpha: float, looks: int, grid: int = 1201) -> tuple[float, ...]:
    """Two-sided O'Brien-Fleming critical values z_k = c sqrt(K / k) for K = ``looks`` equally
    spaced looks: c such that a statistic that is N(0, 1) at every look (a Brownian motion over
    the information fraction) passes some z_k with probability ``alpha``. By numerical
    integration of its density over the continuation region (Armitage, McPherson & Rowe 1969)."""
    if looks == 1:
        return (float(norm.ppf(1 - alpha / 2)),)
    t = np.arange(1, looks + 1) / looks

    def crossing(c: float) -> float:
        w = c * np.sqrt(looks / np.arange(1, looks + 1)) * np.sqrt(t)  # the bounds on W(t) = Z sqrt(t)
        x = np.linspace(-w[0], w[0], grid)
        f = norm.pdf(x / np.sqrt(t[0])) / np.sqrt(t[0])
        for k in range(1, looks):
            y = np.linspace(-w[k], w[k], grid)
            s = np.sqrt(t[k] - t[k - 1])
            weights = np.full(grid, x[1] - x[0])
            weights[[0, -1]] /= 2  # the trapezoid rule
            f = (norm.pdf((y[:, None] - x[None, :]) / s) / s) @ (f * weights)
            x = y
        return 1.0 - float(np.trapezoid(f, x))

    c = brentq(lambda c: crossing(c) - alpha, 0.5, 12.0, xtol=1e-10)
    return tuple(float(c * math.sqrt(looks / k)) for k in range(1, looks + 1))


def look_runs(n: int, looks: int) -> list[int]:
    """The runs per arm at each of ``looks`` equally spaced looks of a claim of n runs."""
    return [math.ceil(n * k / looks) for k in range(1, looks + 1)]


def power(e: float, sd_a: float, sd_b: float, gap_b: float, n: int, alpha: float, m: int) -> float:
    """Pr(lo > 0) when the true effect is e > 0, at n runs per arm: Phi(e / se - z)."""
    if not (e > 0 and gap_b != 0 and n >= 2):
        return math.nan
    se = gap_se(sd_a, sd_b, gap_b, e, n)
    return 1.0 if se == 0 else float(norm.cdf(e / se - z_of(alpha, m)))


def runs_for_power(
    e: float, sd_a: float, sd_b: float, gap_b: float, alpha: float, m: int, target: float = 0.9
) -> float:
    """The least n per arm with ``power`` >= target (closed form; inf when e <= 0)."""
    if not (e > 0 and gap_b != 0):
        return math.inf
    k = (z_of(alpha, m) + norm.ppf(target)) * gap_se(sd_a, sd_b, gap_b, e, 1) / e
    return float(max(2, math.ceil(k**2))) if math.isfinite(k) else math.inf


def mde(sd_a: float, sd_b: float, gap_b: float, n: int, alpha: float, m: int, target: float = 0.9) -> float:
    """The least effect e detected with power ``target`` at n runs per arm (fixed point in e)."""
    if gap_b == 0 or n < 2:
        return math.nan
    e = 0.0
    for _ in range(50):
        e_new = (z_of(alpha, m) + norm.ppf(target)) * gap_se(sd_a, sd_b, gap_b, e, n)
        if abs(e_new - e) < 1e-12:
            break
        e = e_new
    return float(e) if e <= 1 else math.inf  # e cannot pass 1 (A at the best value): not detectable


def simulated_power(
    draw_a, draw_b, best: float, n: int, alpha: float, m: int, sims: int = 400, n_boot: int = 400, seed: int = 0
) -> float:
    """Pr(lo > 0) by simulation: ``draw_a(rng, n)``, ``draw_b(rng, n)`` give one experiment's runs,
    decided by the same interval as ``decide_shift``."""
    rng = np.random.default_rng(seed)
    z = z_of(alpha, m)
    hits = 0
    for i in range(sims):
        a, b = draw_a(rng, n), draw_b(rng, n)
        e = gap_effect(a, b, best)
        hits += e - z * boot_sd(a, b, best, n_boot, seed + 1 + i) > 0
    return hits / sims


# --- Trends over a grid (Figs. 5 and 13): a stratified Jonckheere-Terpstra statistic ---


def trend_tau(groups: list[list[np.ndarray]]) -> float:
    """Kendall-type trend of a grid: ``groups[s][k]`` are the runs at level k (increasing) of
    the axis under test, in stratum s (a level of the other axis). tau is the share of
    cross-level pairs (i < j, same stratum) with y_j > y_i minus the share with y_j < y_i:
    +1 when the metric rises with the axis in every pair, 0 with no trend; ties count 0."""
    num = den = 0.0
    for strata in groups:
        for i in range(len(strata)):
            xi = np.sort(strata[i])
            for j in range(i + 1, len(strata)):
                yj = strata[j]
                below = np.searchsorted(xi, yj, side="left").sum()  # pairs with x_i < y_j
                above = (xi.size - np.searchsorted(xi, yj, side="right")).sum()  # x_i > y_j
                num += below - above
                den += xi.size * yj.size
    return float(num / den) if den else math.nan


def trend_sd(groups: list[list[np.ndarray]]) -> float:
    """The sd of ``trend_tau`` in closed form (plan v4): tau's numerator is a sum of two-sample
    U-statistics of sign(y_j - x_i), and its Hajek projection gives Var = sum over every run x of
    level k of a stratum, n_k Var(phi_k(x)), where phi_k(x) = sum over the stratum's other levels of
    (#runs above x - #runs below x) at the higher levels and (#below - #above) at the lower ones."""
    var = den = 0.0
    for strata in groups:
        sorted_ = [np.sort(g) for g in strata]
        for k, xs in enumerate(strata):
            phi = np.zeros(xs.size)
            for j, ys in enumerate(sorted_):
                if j == k:
                    continue
                below = np.searchsorted(ys, xs, side="left")  # runs of level j below x
                above = ys.size - np.searchsorted(ys, xs, side="right")
                phi += (above - below) if j > k else (below - above)
                if j > k:
                    den += xs.size * ys.size
            var += xs.size * float(np.var(phi, ddof=1)) if xs.size > 1 else 0.0
    return math.sqrt(var) / den if den else math.nan


def trend_test(
    groups: list[list[np.ndarray]],
    alpha: float,
    m: int,
    margin: float,
    n_boot: int = 1000,
    seed: int = 0,
    sd_method: str = "bootstrap",
    knife_edge: float | None = None,
) -> dict:
    """tau, its interval tau +- z sd at 1 - alpha/m (sd: ``trend_sd``'s closed form under plan v4's
    ``[test] sd = "delta"``; else a bootstrap resampling runs within each grid cell), and the sized
    verdict without a paper's size (the paper gives none for its trends): replicated (lo > 0, the
    direction), reversed (hi < 0), no effect (inside +-margin), else inconclusive; with its
    distance to the nearest boundary and knife-edge flag as ``decide_shift`` has them."""
    groups = [[np.asarray(g, float)[np.isfinite(g)] for g in strata] for strata in groups]
    tau = trend_tau(groups)
    if sd_method == "delta":
        sd = trend_sd(groups)
    else:
        rng = np.random.default_rng(seed)
        boots = [
            trend_tau([[g[rng.integers(0, g.size, g.size)] for g in strata] for strata in groups])
            for _ in range(n_boot)
        ]
        sd = float(np.std(boots, ddof=1))
    z = z_of(alpha, m)
    lo, hi = tau - z * sd, tau + z * sd
    nan = math.nan
    verdict = sized_verdict(lo, hi, nan, nan, margin)
    distance = sized_distance(lo, hi, nan, nan, sd, nan, margin)
    n = min(g.size for strata in groups for g in strata)
    edge = knife_edge_of(verdict, distance, z, n, sd_method, n_boot, knife_edge)
    return {"tau": tau, "sd": sd, "ci": (lo, hi), "z": z, "distance": distance, "knife_edge": edge, "verdict": verdict}


# --- A physics change, claim by claim: Delta e = e_changed - e_base on paired runs ---


def _paired_draws(rng, n_base: int, n_changed: int, n_boot: int):
    """Bootstrap indices of one arm's runs: runs 0 .. n_changed - 1, which both physics share (run k
    has one seed on both), drawn once for both; the base's extra runs apart. (base, changed)."""
    shared = rng.integers(0, n_changed, (n_boot, n_changed))
    if n_base == n_changed:
        return shared, shared
    extra = n_changed + rng.integers(0, n_base - n_changed, (n_boot, n_base - n_changed))
    return np.concatenate([shared, extra], axis=1), shared


def _finite_pairs(base, changed):
    """One arm's runs with a metric on both physics where they share a run (k < changed.size), and
    the base's extra runs with one: a run without the metric drops out."""
    n = changed.size
    ok = np.isfinite(base[:n]) & np.isfinite(changed)
    extra = base[n:][np.isfinite(base[n:])]
    return np.concatenate([base[:n][ok], extra]), changed[ok]


def change_draws(a0, b0, a1, b1, best: float, n_boot: int = N_BOOT, seed: int = 0):
    """e on the base (a0, b0) and on the changed physics (a1, b1), and n_boot bootstrap draws of both,
    each arm's run indices resampled once for both physics (``_paired_draws``: the pairing is kept
    where the runs share seeds, so their correlation narrows the interval of the difference).
    The changed arms may have fewer runs than the base's (their first runs)."""
    a0, b0, a1, b1 = (np.asarray(x, float) for x in (a0, b0, a1, b1))
    a0, a1 = _finite_pairs(a0, a1)
    b0, b1 = _finite_pairs(b0, b1)
    n = (int(a0.size), int(b0.size), int(a1.size), int(b1.size))
    if min(n) < 2:
        return n, math.nan, math.nan, np.empty(0), np.empty(0)
    rng = np.random.default_rng(seed)
    ia0, ia1 = _paired_draws(rng, a0.size, a1.size, n_boot)
    ib0, ib1 = _paired_draws(rng, b0.size, b1.size, n_boot)
    with np.errstate(divide="ignore", invalid="ignore"):
        mb0, mb1 = b0[ib0].mean(1), b1[ib1].mean(1)
        d0 = -(a0[ia0].mean(1) - mb0) / (mb0 - best)
        d1 = -(a1[ia1].mean(1) - mb1) / (mb1 - best)
    return n, gap_effect(a0, b0, best), gap_effect(a1, b1, best), d0, d1


def finite_sd(x) -> float:
    """The sd (ddof 1) of the finite values of ``x``; NaN with fewer than two."""
    x = x[np.isfinite(x)]
    return float(np.std(x, ddof=1)) if x.size > 1 else math.nan


def delta_effect(a_eq, b_eq, a_mj, b_mj, best: float, z: float, margin: float, n_boot: int = N_BOOT, seed: int = 0):
    """Delta e = e(a_mj, b_mj) - e(a_eq, b_eq) for one claim on the first n runs of each arm (n the
    fewer the two physics drew): its interval Delta e +- z sd, sd by ``change_draws``'s paired
    bootstrap, and its verdict: physics-invariant (the interval inside +-margin), differs (it
    excludes 0), else inconclusive."""
    n_a, n_b = min(len(a_eq), len(a_mj)), min(len(b_eq), len(b_mj))
    n, e_eq, e_mj, d_eq, d_mj = change_draws(a_eq[:n_a], b_eq[:n_b], a_mj[:n_a], b_mj[:n_b], best, n_boot, seed)
    out = {"n": (n[2], n[3]), "z": z}
    if not np.isfinite(e_eq):
        nan = math.nan
        return {**out, "e_eq": nan, "e_mj": nan, "delta": nan, "ci": (nan, nan), "verdict": "inconclusive"}
    sd = finite_sd(d_mj - d_eq)
    delta = e_mj - e_eq
    lo, hi = delta - z * sd, delta + z * sd
    if not (np.isfinite(lo) and np.isfinite(hi)):
        verdict = "inconclusive"
    elif -margin <= lo and hi <= margin:
        verdict = "physics-invariant"
    elif lo > 0 or hi < 0:
        verdict = "differs"
    else:
        verdict = "inconclusive"
    return {**out, "e_eq": e_eq, "e_mj": e_mj, "delta": delta, "sd": sd, "ci": (lo, hi), "verdict": verdict}


CHANGE_VERDICTS = ("unchanged", "weakened", "vanished", "reversed", "strengthened", "inconclusive", "not testable here")


def change_intervals(e0: float, e1: float, sd0: float, sd1: float, sd: float, z: float):
    """Delta e = e1 - e0 and the three intervals at z: e on the base and on the changed physics
    (their upper limits capped at e's bound, 1) and Delta e's."""
    delta = e1 - e0
    return (
        delta,
        (e0 - z * sd0, min(1.0, e0 + z * sd0)),
        (e1 - z * sd1, min(1.0, e1 + z * sd1)),
        (delta - z * sd, delta + z * sd),
    )


def change_fields(delta, sd, sd0, sd1, ci0, ci1, ci) -> dict:
    """The fields every change rule reports of a cell, by the names its readers take."""
    return {"delta": delta, "sd": sd, "sd_base": sd0, "sd_changed": sd1, "base_ci": ci0, "changed_ci": ci1, "ci": ci}


def change_verdict(ci_base, ci_changed, ci_delta, margin: float) -> str:
    """The verdict of a claim's change (``analysis/robustness.toml``), from the intervals of e on
    the base, of e on the changed physics, and of Delta e, in this order:

        reversed      Delta e's hi < 0, the base's lo > 0, the changed e's hi < 0
        vanished      Delta e's hi < 0, the base's lo > 0, the changed e inside +-margin with lo <= 0
        unchanged     Delta e inside +-margin
        weakened      Delta e's hi < 0
        strengthened  Delta e's lo > 0
        inconclusive  otherwise
    """
    (lo0, hi0), (lo1, hi1), (dlo, dhi) = ci_base, ci_changed, ci_delta
    if not all(np.isfinite(v) for v in (lo0, hi0, lo1, hi1, dlo, dhi)):
        return "inconclusive"
    if dhi < 0 and lo0 > 0 and hi1 < 0:
        return "reversed"
    if dhi < 0 and lo0 > 0 and -margin <= lo1 <= 0 and hi1 <= margin:
        return "vanished"
    if -margin <= dlo and dhi <= margin:
        return "unchanged"
    if dhi < 0:
        return "weakened"
    if dlo > 0:
        return "strengthened"
    return "inconclusive"


def change_power(e_base: float, sd: float, z: float) -> float:
    """Pr(Delta e's hi < 0) when the base effect vanished (true Delta e = -e_base), at the sd of
    Delta e: the rule's power to see the change. NaN when the base shows no positive effect."""
    if not (e_base > 0 and np.isfinite(sd)):
        return math.nan
    return 1.0 if sd == 0 else float(norm.cdf(e_base / sd - z))


def change_mde(sd: float, z: float, target: float) -> float:
    """The least |Delta e| the rule detects with power ``target`` at the sd of Delta e."""
    return float((z + norm.ppf(target)) * sd) if np.isfinite(sd) else math.nan


def change_se(sd_a: float, sd_b: float, gap_b: float, e_base: float, n_changed: int, n_base: int) -> float:
    """The design's sd of Delta e when the base effect vanished: the changed arms with the base's
    spread at n_changed runs and e = 0, the base at n_base runs and e_base, no credit for pairing."""
    return math.hypot(gap_se(sd_a, sd_b, gap_b, 0.0, n_changed), gap_se(sd_a, sd_b, gap_b, e_base, n_base))


def runs_for_change(
    e_base: float, sd_a: float, sd_b: float, gap_b: float, n_base: int, z: float, target: float
) -> float:
    """The least runs per arm on the changed physics with ``change_power`` >= target at the design's
    sd (``change_se``); inf when the base's own runs leave too wide an interval for any count."""
    if not (e_base > 0 and gap_b != 0):
        return math.inf
    room = (e_base / (z + norm.ppf(target))) ** 2 - gap_se(sd_a, sd_b, gap_b, e_base, n_base) ** 2
    if room <= 0:
        return math.inf
    return float(max(2, math.ceil(gap_se(sd_a, sd_b, gap_b, 0.0, 1) ** 2 / room)))


def change_effect(
    a0,
    b0,
    a1,
    b1,
    best: float,
    z: float,
    margin: float,
    target: float = 0.8,
    n_boot: int = N_BOOT,
    seed: int = 0,
    bounds: tuple = (),
    at: float = AT_BOUND,
) -> dict:
    """One claim on the base (a0, b0) and on a changed physics (a1, b1; their run k shares run k's
    seed): e on each with its interval e +- z sd, Delta e = e_changed - e_base with its interval,
    all from one paired bootstrap (``change_draws``), the verdict (``change_verdict``), and the
    cell's own power and MDE from the sd of Delta e (``change_power``, ``change_mde``). Not
    testable here when >= ``at`` of both changed arms sit at one value of (best, *bounds)."""
    n, e0, e1, d0, d1 = change_draws(a0, b0, a1, b1, best, n_boot, seed)
    nan = math.nan
    out = {"n": n, "z": z, "e_base": e0, "e_changed": e1, "delta": nan, "sd": nan}
    out |= {"base_ci": (nan, nan), "changed_ci": (nan, nan), "ci": (nan, nan), "power": nan, "mde": nan}
    x1, y1 = np.asarray(a1, float), np.asarray(b1, float)
    bound = next((v for v in (best, *bounds) if np.mean(x1 == v) >= at and np.mean(y1 == v) >= at), None)
    if bound is not None:
        return {**out, "bound": bound, "verdict": "not testable here"}
    if not (np.isfinite(e0) and np.isfinite(e1)):
        return {**out, "bound": None, "verdict": "inconclusive"}
    sd0, sd1, sd = finite_sd(d0), finite_sd(d1), finite_sd(d1 - d0)
    delta, ci0, ci1, ci = change_intervals(e0, e1, sd0, sd1, sd, z)
    return {
        **out,
        **change_fields(delta, sd, sd0, sd1, ci0, ci1, ci),
        "power": change_power(e0, sd, z),
        "mde": change_mde(sd, z, target),
        "bound": None,
        "verdict": change_verdict(ci0, ci1, ci, margin),
    }


# --- Plan v4's change rule: closed-form paired sds, a margin relative to the base effect ---------


def _paired_var(x0, x1, w0: float, w1: float) -> float:
    """Var(w1 mean(x1) - w0 mean(x0)) where x1's runs are x0's first x1.size runs (paired: run k
    of both shares its seed): cov(mean x0, mean x1) = cov(x0_k, x1_k) / x0.size."""
    n0, n1 = x0.size, x1.size
    c = float(np.cov(x0[:n1], x1)[0, 1]) if n1 > 1 else 0.0
    return w1**2 * float(np.var(x1, ddof=1)) / n1 + w0**2 * float(np.var(x0, ddof=1)) / n0 - 2 * w0 * w1 * c / n0


def change_sds(a0, b0, a1, b1, best: float) -> tuple[float, float, float]:
    """The delta method's sds of e on the base (a0, b0), of e on the changed physics (a1, b1; their
    runs the base's first, paired) and of Delta e = e_changed - e_base, in closed form: with
    A = mean a - best, B = mean b - best, de = -dA / B + A dB / B^2, so Delta e's variance is arm a's
    Var(mean a1 / B1 - mean a0 / B0) plus arm b's Var(A1 mean b1 / B1^2 - A0 mean b0 / B0^2)."""
    a0, b0, a1, b1 = (np.asarray(x, float) for x in (a0, b0, a1, b1))
    A0, B0, A1, B1 = a0.mean() - best, b0.mean() - best, a1.mean() - best, b1.mean() - best
    if B0 == 0 or B1 == 0:
        return math.nan, math.nan, math.nan
    var = _paired_var(a0, a1, 1 / B0, 1 / B1) + _paired_var(b0, b1, A0 / B0**2, A1 / B1**2)
    return delta_sd(a0, b0, best), delta_sd(a1, b1, best), math.sqrt(max(var, 0.0))


CHANGE_VERDICTS_V4 = (
    "unchanged",
    "weakened",
    "vanished",
    "reversed",
    "strengthened",
    "no base effect",
    "inconclusive",
    "not testable here",
)


def relative_verdicts(lo0, lo1, hi1, dlo, dhi, e0, rel: float) -> np.ndarray:
    """Plan v4's change rule, elementwise, with the margin M = rel * e0 (the base's own effect),
    first match wins:

        no base effect  the base's lo <= 0: no effect on the base to keep or lose
        reversed        Delta e's hi < 0 and the changed e's hi < 0
        vanished        Delta e's hi < 0 and the changed e inside +-M with its lo <= 0
        unchanged       Delta e inside +-M: less than rel of the base effect lost (or gained)
        weakened        Delta e's hi < 0
        strengthened    Delta e's lo > 0
        inconclusive    otherwise (and wherever a limit is NaN)
    """
    lo0, lo1, hi1, dlo, dhi, e0 = np.broadcast_arrays(*(np.asarray(x, float) for x in (lo0, lo1, hi1, dlo, dhi, e0)))
    M = rel * e0
    v = np.full(lo0.shape, "inconclusive", dtype=object)
    with np.errstate(invalid="ignore"):
        v[dlo > 0] = "strengthened"
        v[dhi < 0] = "weakened"
        v[(-M <= dlo) & (dhi <= M)] = "unchanged"
        v[(dhi < 0) & (-M <= lo1) & (lo1 <= 0) & (hi1 <= M)] = "vanished"
        v[(dhi < 0) & (hi1 < 0)] = "reversed"
        v[lo0 <= 0] = "no base effect"
    finite = np.isfinite(lo0) & np.isfinite(lo1) & np.isfinite(hi1) & np.isfinite(dlo) & np.isfinite(dhi)
    v[~finite] = "inconclusive"
    return v


def relative_verdict(lo0, lo1, hi1, dlo, dhi, e0, rel: float) -> str:
    return str(relative_verdicts(lo0, lo1, hi1, dlo, dhi, e0, rel)[()])


def relative_distance(lo0, lo1, hi1, dlo, dhi, e0, rel, sds: dict) -> float:
    """``boundary_distance`` of ``relative_verdict`` (sds: lo0, lo1, hi1, dlo, dhi's own)."""
    M = rel * e0

    def decide(lo0, lo1, hi1, dlo, dhi):
        return relative_verdict(lo0, lo1, hi1, dlo, dhi, e0, rel)

    limits = {"lo0": lo0, "lo1": lo1, "hi1": hi1, "dlo": dlo, "dhi": dhi}
    edges = {"lo0": (0.0,), "lo1": (0.0, -M), "hi1": (0.0, M), "dlo": (0.0, -M), "dhi": (0.0, M)}
    return boundary_distance(decide, limits, sds, edges)


def change_outcomes(e0, sd0, sd1, sd, z, rel, delta, sims: int = 4000, seed: int = 0) -> dict:
    """The rule's verdicts when the true e on the base is e0 and the true Delta e is ``delta``:
    the share of each verdict over ``sims`` experiments whose (e_base, e_changed) estimates are
    normal with the sds sd0, sd1 and the covariance that gives Delta e the sd ``sd`` (the
    cell's own, as the deciding intervals take them). A fixed seed: the same shares every time."""
    if not all(np.isfinite(x) for x in (e0, sd0, sd1, sd)):
        return {}
    rho = float(np.clip((sd0**2 + sd1**2 - sd**2) / (2 * sd0 * sd1), -1.0, 1.0)) if sd0 * sd1 > 0 else 0.0
    u, w = np.random.default_rng(seed).standard_normal((2, sims))
    e0h, e1h = e0 + sd0 * u, e0 + delta + sd1 * (rho * u + math.sqrt(1 - rho**2) * w)
    dh = e1h - e0h
    v = relative_verdicts(
        e0h - z * sd0, e1h - z * sd1, np.minimum(1.0, e1h + z * sd1), dh - z * sd, dh + z * sd, e0h, rel
    )
    names, counts = np.unique(v.astype(str), return_counts=True)
    return {str(k): float(c) / sims for k, c in zip(names, counts)}


def change_powers(e0, sd0, sd1, sd, z, rel, sims: int = 4000, seed: int = 0) -> tuple[float, float]:
    """The power of each verdict for its own event, by simulating the rule (``change_outcomes``):
    Pr(unchanged) when the effect is kept (Delta e = 0), Pr(vanished or reversed) when it is lost
    (Delta e = -e0). NaN where the base shows no positive effect."""
    if not (np.isfinite(e0) and e0 > 0):
        return math.nan, math.nan
    kept = change_outcomes(e0, sd0, sd1, sd, z, rel, 0.0, sims, seed)
    lost = change_outcomes(e0, sd0, sd1, sd, z, rel, -e0, sims, seed)
    if not kept:
        return math.nan, math.nan
    return kept.get("unchanged", 0.0), lost.get("vanished", 0.0) + lost.get("reversed", 0.0)


def relative_change(
    a0, b0, a1, b1, best: float, z: float, rel: float, knife_edge: float | None = None, bounds: tuple = (), at=AT_BOUND
) -> dict:
    """Plan v4's change rule for one claim on the base (a0, b0) and a changed physics (a1, b1; run k
    of both shares run k's seed): e on each and Delta e, with closed-form paired sds (``change_sds``)
    and intervals at z; ``holds``: the changed e's interval excludes 0 (the claim holds there); the
    verdict (``relative_verdicts``, margin rel * e_base); each verdict's power under the two
    alternatives that matter (``change_powers``); the distance to the nearest boundary and the
    knife-edge flag as ``decide_shift`` has them."""
    a0, b0, a1, b1 = (np.asarray(x, float) for x in (a0, b0, a1, b1))
    x1, y1 = a1, b1
    a0, a1 = _finite_pairs(a0, a1)
    b0, b1 = _finite_pairs(b0, b1)
    n = (int(a0.size), int(b0.size), int(a1.size), int(b1.size))
    nan = math.nan
    out = {"n": n, "z": z, "rel_margin": rel, "e_base": nan, "e_changed": nan, "delta": nan, "sd": nan}
    out |= {"base_ci": (nan, nan), "changed_ci": (nan, nan), "ci": (nan, nan), "holds": False}
    out |= {"power_kept": nan, "power_lost": nan, "mde": nan, "distance": nan, "knife_edge": False, "bound": None}
    bound = next((v for v in (best, *bounds) if np.mean(x1 == v) >= at and np.mean(y1 == v) >= at), None)
    if bound is not None:
        return {**out, "bound": bound, "verdict": "not testable here"}
    if min(n) < 2:
        return {**out, "verdict": "inconclusive"}
    e0, e1 = gap_effect(a0, b0, best), gap_effect(a1, b1, best)
    sd0, sd1, sd = change_sds(a0, b0, a1, b1, best)
    if not all(np.isfinite(x) for x in (e0, e1, sd0, sd1, sd)):
        return {**out, "e_base": e0, "e_changed": e1, "verdict": "inconclusive"}
    delta, ci0, ci1, ci = change_intervals(e0, e1, sd0, sd1, sd, z)
    verdict = relative_verdict(ci0[0], ci1[0], ci1[1], ci[0], ci[1], e0, rel)
    sds = {"lo0": sd0, "lo1": sd1, "hi1": sd1, "dlo": sd, "dhi": sd}
    distance = relative_distance(ci0[0], ci1[0], ci1[1], ci[0], ci[1], e0, rel, sds)
    kept, lost = change_powers(e0, sd0, sd1, sd, z, rel)
    return {
        **out,
        "e_base": e0,
        "e_changed": e1,
        **change_fields(delta, sd, sd0, sd1, ci0, ci1, ci),
        "holds": bool(ci1[0] > 0),
        "power_kept": kept,
        "power_lost": lost,
        "mde": change_mde(sd, z, 0.8),
        "distance": distance,
        "knife_edge": knife_edge_of(verdict, distance, z, min(n), "delta", None, knife_edge),
        "verdict": verdict,
    }
