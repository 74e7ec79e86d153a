"""Statistics for comparing methods: bootstrap confidence intervals, a rank test, verdicts.

A claim compares a metric of two methods, A and B, in a stated direction ("A lower
than B", or "higher"), with the paper's own means as the claimed effect. Runs of
different methods are independent samples, so the effect is the difference of means
with a percentile-bootstrap 95% CI (each sample resampled on its own, 2000 times, fixed
seed) and the p-value is the two-sided Mann-Whitney U test. The verdict:

- replicated: p < 0.05 and the effect has the claimed sign;
- not replicated: p < 0.05 with the opposite sign, or p >= 0.05 while the CI holds 0
  and excludes the paper's own effect (no effect seen, and the paper's size ruled out);
- inconclusive: otherwise (too few runs or too small a difference to tell).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import mannwhitneyu

ALPHA = 0.05
N_BOOT = 2000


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


def compare(a, b, direction: str, paper_effect: float | None = None) -> dict:
    """Test the claim "mean(a) is {direction} than mean(b)"; direction "lower" or "higher"."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    effect = float(a.mean() - b.mean()) if a.size and b.size else math.nan
    if a.size < 2 or b.size < 2:
        return {"effect": effect, "ci": (math.nan, math.nan), "p": math.nan, "verdict": "inconclusive", "n": (a.size, b.size)}
    ci = diff_ci(a, b)
    p = 1.0 if np.all(a == a[0]) and np.all(b == a[0]) else float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
    sign = -1 if direction == "lower" else 1
    if p < ALPHA and sign * effect > 0:
        verdict = "replicated"
    elif p < ALPHA:
        verdict = "not replicated"
    elif paper_effect is not None and ci[0] <= 0 <= ci[1] and not (ci[0] <= paper_effect <= ci[1]):
        verdict = "not replicated"
    else:
        verdict = "inconclusive"
    return {"effect": effect, "ci": ci, "p": p, "verdict": verdict, "n": (a.size, b.size)}
