"""Statistics for comparing methods: a rank test, its shift estimate, Holm, verdicts.

A claim compares a metric of two methods, A and B, in a stated direction ("A lower
than B", or "higher"), with the paper's own means as the claimed effect. Runs of
different methods are independent samples. Direction, p-value and interval all come
from one statistic, the Mann-Whitney U of A against B:

- direction: the sign of U_A - n_A n_B / 2 (more pairs with A above B than below);
- p: the two-sided Mann-Whitney p (scipy, asymptotic with the tie correction);
- effect: the Hodges-Lehmann shift, the median of all n_A n_B differences a_i - b_j,
  which is above 0 exactly when U says A is above B (ties aside), with its
  distribution-free 95% interval (Moses: order statistics of the differences at the
  ranks given by U's normal approximation);
- the difference of means (with a percentile-bootstrap CI) is reported beside it, for
  reading against the paper's means, but decides nothing.

Across a family of claims the p-values are adjusted by Holm's step-down method
(family-wise error 0.05); both raw and adjusted p are shown and the verdict uses the
adjusted one:

- not testable here: the metric sits at the same bound (a ceiling or floor, e.g. success
  1.0, TS 397) in at least 90% of the runs of both methods, so no method can be seen
  to beat the other;
- replicated: adjusted p < 0.05 and the direction is the claimed one;
- not replicated: adjusted p < 0.05 the other way, or adjusted p >= 0.05 while the
  bootstrap interval of the difference of means holds 0 and excludes the paper's own
  effect (the difference of its means, so like is compared with like): no effect seen,
  and the paper's size ruled out;
- inconclusive: otherwise.

Runs with a NaN metric (a mountain-car run with no successful test episode has no TLE)
are left out of the test and counted in ``nan``; they are shown beside the verdict.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import mannwhitneyu, norm

ALPHA = 0.05
N_BOOT = 2000
AT_BOUND = 0.9  # share of each method's runs at one bound that makes a claim "not testable here"


def bootstrap_ci(x, stat=np.mean, n=N_BOOT, seed=0, level=0.95) -> tuple[float, float]:
    """Percentile-bootstrap CI of ``stat`` of the sample ``x``."""
    x = np.asarray(x, dtype=float)
    rng = np.random.default_rng(seed)
    boots = stat(x[rng.integers(0, x.size, size=(n, x.size))], axis=1)
    lo, hi = np.quantile(boots, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def diff_ci(a, b, n=N_BOOT, seed=0, level=0.95) -> tuple[float, float]:
    """Percentile-bootstrap CI of mean(a) - mean(b), a and b resampled independently."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    rng = np.random.default_rng(seed)
    d = a[rng.integers(0, a.size, (n, a.size))].mean(1) - b[rng.integers(0, b.size, (n, b.size))].mean(1)
    lo, hi = np.quantile(d, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def hodges_lehmann(a, b, level=0.95) -> tuple[float, tuple[float, float]]:
    """The Hodges-Lehmann shift median(a_i - b_j) and its Moses interval at ``level``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = np.sort((a[:, None] - b[None, :]).ravel())
    n1, n2 = a.size, b.size
    z = norm.ppf(0.5 + level / 2)
    c = int(math.floor(n1 * n2 / 2 - z * math.sqrt(n1 * n2 * (n1 + n2 + 1) / 12)))
    lo = d[c] if 0 <= c < d.size else -math.inf  # 0-based: the (c+1)-th smallest
    hi = d[d.size - 1 - c] if 0 <= c < d.size else math.inf
    return float(np.median(d)), (float(lo), float(hi))


def holm(p: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values (NaN stays NaN and is not counted in the family)."""
    idx = [i for i, v in enumerate(p) if np.isfinite(v)]
    order = sorted(idx, key=lambda i: p[i])
    m = len(order)
    out = [math.nan] * len(p)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


def at_bound(a, b, bounds: tuple) -> float | None:
    """The bound (of ``bounds``) at which >= AT_BOUND of both samples sit, if any."""
    for v in bounds:
        if np.mean(a == v) >= AT_BOUND and np.mean(b == v) >= AT_BOUND:
            return v
    return None


def compare(a, b, direction: str, paper_effect: float | None = None, bounds: tuple = ()) -> dict:
    """Test the claim "a is {direction} than b" (direction "lower" or "higher"), before
    any family-wise adjustment (``verdict`` is then re-decided by ``decide``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    nan = (int(np.sum(~np.isfinite(a))), int(np.sum(~np.isfinite(b))))
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    out = {
        "n": (a.size, b.size),
        "nan": nan,
        "paper_effect": paper_effect,
        "mean_diff": float(a.mean() - b.mean()) if a.size and b.size else math.nan,
        "effect": math.nan,
        "ci": (math.nan, math.nan),
        "mean_ci": (math.nan, math.nan),
        "p": math.nan,
        "side": 0,
        "bound": None,
        "direction": direction,
    }
    if a.size < 2 or b.size < 2:
        return decide(out)
    out["bound"] = at_bound(a, b, bounds)
    out["effect"], out["ci"] = hodges_lehmann(a, b)
    out["mean_ci"] = diff_ci(a, b)
    if np.all(a == a[0]) and np.all(b == a[0]):
        out["p"], out["side"] = 1.0, 0
    else:
        u = mannwhitneyu(a, b, alternative="two-sided")
        out["p"] = float(u.pvalue)
        out["side"] = int(np.sign(u.statistic - a.size * b.size / 2))
    return decide(out)


def decide(r: dict, p: float | None = None) -> dict:
    """The verdict of a comparison at p-value ``p`` (default: its raw p)."""
    p = r["p"] if p is None else p
    want = -1 if r["direction"] == "lower" else 1
    pe, (lo, hi) = r["paper_effect"], r["mean_ci"]  # the paper's effect is a difference of means
    if r["bound"] is not None:
        verdict = "not testable here"
    elif not np.isfinite(p):
        verdict = "inconclusive"
    elif p < ALPHA and r["side"] == want:
        verdict = "replicated"
    elif p < ALPHA and r["side"] == -want:
        verdict = "not replicated"
    elif pe is not None and lo <= 0 <= hi and not (lo <= pe <= hi):
        verdict = "not replicated"
    else:
        verdict = "inconclusive"
    return {**r, "verdict": verdict}


def adjust(results: list[dict]) -> list[dict]:
    """Holm-adjust the family's p-values and re-decide every verdict on them."""
    adjusted = holm([r["p"] for r in results])
    return [
        decide({**r, "p_holm": q}, q) if "p" in r and r.get("side") is not None else r
        for r, q in zip(results, adjusted)
    ]


# --- The confirmatory rule (analysis/plan.toml): effects on the baseline's gap, sized verdicts ---
#
# A claim "A is better than B" in a metric whose best attainable value is ``best`` (TS 397, P
# 13, success 1, the rest 0) is measured on the scale of B's gap to that value:
#
#     r = (mean A - mean B) / (mean B - best),   e = -r  (e > 0: A closes that share of B's gap)
#
# so a method that halves the baseline's distance from the optimum has e = 0.5 whatever the
# level of the baseline, ours or the paper's (whose e_p comes from its own means). The
# interval is e_hat +- z sd_boot at level 1 - alpha/m (Bonferroni over the claim's family of
# m tests; sd_boot from resampling A's and B's runs independently), and every verdict reads
# that one interval [lo, hi]:
#
#   not testable here  >= at_bound of both samples sit at one bound (no method can be seen to beat the other)
#   replicated         lo > 0 and lo <= e_p <= hi   (the claimed direction, consistent with the paper's size)
#   larger             lo > 0 and lo > e_p          (the claimed direction, more than the paper's)
#   smaller            lo > 0 and hi < e_p          (the claimed direction, excludes 0 and the paper's size)
#   reversed           hi < 0
#   no effect          -margin <= lo and hi <= margin, e_p outside [lo, hi]
#   inconclusive       otherwise (stated with the claim's power)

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


def z_of(alpha: float, m: int) -> float:
    """The two-sided Bonferroni critical value for a family of m tests."""
    return float(norm.ppf(1 - alpha / (2 * max(m, 1))))


def sized_verdict(lo: float, hi: float, paper: float | None, margin: float) -> str:
    """The verdict of the interval [lo, hi] of e against the paper's e_p (see above)."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "inconclusive"
    has_paper = paper is not None and np.isfinite(paper)
    if lo > 0:
        if not has_paper or lo <= paper <= hi:
            return "replicated"
        return "larger" if lo > paper else "smaller"
    if hi < 0:
        return "reversed"
    if -margin <= lo and hi <= margin and not (has_paper and lo <= paper <= hi):
        return "no effect"
    return "inconclusive"


def gap_se(sd_a: float, sd_b: float, gap_b: float, e: float, n: int) -> float:
    """Normal-theory sd of e at n runs per arm (delta method: e = 1 - (mean a - best)/(mean b - best),
    the ratio R = 1 - e of two independent means)."""
    return math.sqrt(sd_a**2 + (1 - e) ** 2 * sd_b**2) / (abs(gap_b) * math.sqrt(n))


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
    return float(max(2, math.ceil(k**2)))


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
) -> dict:
    """The sized comparison of one claim: e, its interval at 1 - alpha/m, the verdict. ``bounds``:
    the values the metric cannot pass (its best first); at one of them in >= ``at`` of both
    samples, the claim is not testable here."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    nan = (int(np.sum(~np.isfinite(a))), int(np.sum(~np.isfinite(b))))
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    out = {
        "n": (a.size, b.size),
        "nan": nan,
        "paper_effect": paper,
        "effect": math.nan,
        "sd": math.nan,
        "ci": (math.nan, math.nan),
        "z": z_of(alpha, m),
        "bound": None,
        "mean_diff": float(a.mean() - b.mean()) if a.size and b.size else math.nan,
    }
    if a.size < 2 or b.size < 2:
        return {**out, "verdict": "inconclusive"}
    out["bound"] = bound = next((v for v in (best, *bounds) if np.mean(a == v) >= at and np.mean(b == v) >= at), None)
    if bound is not None or np.mean(b) == best:
        return {**out, "bound": best if bound is None else bound, "verdict": "not testable here"}
    e = gap_effect(a, b, best)
    sd = boot_sd(a, b, best, n_boot, seed)
    lo, hi = e - out["z"] * sd, e + out["z"] * sd
    return {**out, "effect": e, "sd": sd, "ci": (lo, hi), "verdict": sized_verdict(lo, hi, paper, margin)}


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


def trend_test(
    groups: list[list[np.ndarray]], alpha: float, m: int, margin: float, n_boot: int = 1000, seed: int = 0
) -> dict:
    """tau, its interval tau +- z sd_boot at 1 - alpha/m (runs resampled within each grid cell),
    and ``sized_verdict`` without a paper's size (the paper gives none for its trends): replicated
    (lo > 0, the direction), reversed (hi < 0), no effect (inside +-margin), else inconclusive."""
    groups = [[np.asarray(g, float)[np.isfinite(g)] for g in strata] for strata in groups]
    tau = trend_tau(groups)
    rng = np.random.default_rng(seed)
    boots = [
        trend_tau([[g[rng.integers(0, g.size, g.size)] for g in strata] for strata in groups]) for _ in range(n_boot)
    ]
    sd = float(np.std(boots, ddof=1))
    z = z_of(alpha, m)
    lo, hi = tau - z * sd, tau + z * sd
    return {"tau": tau, "sd": sd, "ci": (lo, hi), "z": z, "verdict": sized_verdict(lo, hi, None, margin)}
