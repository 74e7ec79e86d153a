"""The exploratory rule: a rank test, its shift estimate, Holm, verdicts (the reports before the
confirmatory plan: ``analysis.reproduce``, ``analysis.claims``, ``analysis.robustness``).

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
