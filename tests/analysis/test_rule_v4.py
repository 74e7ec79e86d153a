"""Plan v4's rule (``analysis/stats/confirmatory.py``): closed-form sds that no resampling seed moves,
each verdict's distance to its nearest boundary and its knife-edge flag, and the change rule whose
margin is relative to the base effect, with its power by simulating the rule."""

import math

import numpy as np
import pytest

from analysis.stats.confirmatory import (
    boot_sd,
    boundary_distance,
    change_draws,
    change_powers,
    change_sds,
    decide_shift,
    delta_sd,
    gap_effect,
    relative_change,
    relative_verdict,
    sized_verdict,
    trend_sd,
    trend_test,
)


# --- closed-form sds ------------------------------------------------------------------------------


def test_the_delta_methods_sd_is_the_bootstrap_sd_without_its_seed():
    """On skewed arms of unequal size (an exponential and a lognormal), the closed form is within
    4% of a 40,000-draw bootstrap, and a shift decided by it is the same at every seed."""
    rng = np.random.default_rng(3)
    a, b = rng.exponential(60.0, 150), rng.lognormal(np.log(90.0), 0.5, 230)
    closed, boot = delta_sd(a, b, 0.0), boot_sd(a, b, 0.0, 40_000, 1)
    assert abs(closed / boot - 1) < 0.04, (closed, boot)
    by_seed = {decide_shift(a, b, 0.0, 0.3, 0.05, 4, 0.1, seed=k, sd_method="delta")["sd"] for k in range(5)}
    assert by_seed == {closed}
    assert len({decide_shift(a, b, 0.0, 0.3, 0.05, 4, 0.1, seed=k)["sd"] for k in range(5)}) == 5  # v3's moves


def test_the_paired_closed_form_sd_is_the_paired_bootstraps():
    """Delta e's sd on paired runs (the changed arms the base's first runs) against the paired
    bootstrap's, with the base holding extra runs; and the pairing narrows it, as it must."""
    rng = np.random.default_rng(5)
    b0, a0 = rng.normal(100, 20, 400), rng.normal(80, 20, 400)
    a1, b1 = a0[:250] + rng.normal(3, 8, 250), b0[:250] + rng.normal(0, 8, 250)
    sd0, sd1, sd = change_sds(a0, b0, a1, b1, 0.0)
    _, _, _, d0, d1 = change_draws(a0, b0, a1, b1, 0.0, 40_000, 2)
    for mine, theirs in ((sd0, np.std(d0)), (sd1, np.std(d1)), (sd, np.std(d1 - d0))):
        assert abs(mine / theirs - 1) < 0.04, (mine, theirs)
    assert sd < 0.7 * math.hypot(sd0, sd1)  # paired runs share their seed (unpaired: the hypot itself)


def test_the_trends_closed_form_sd_is_the_bootstraps_with_ties():
    rng = np.random.default_rng(7)
    groups = [[rng.integers(0, 6, 60).astype(float) + 0.4 * k for k in range(4)] for _ in range(3)]
    boots = trend_test(groups, 0.05, 8, 0.05, n_boot=6000, seed=1)["sd"]
    assert abs(trend_sd(groups) / boots - 1) < 0.05, (trend_sd(groups), boots)
    assert trend_test(groups, 0.05, 8, 0.05, sd_method="delta")["sd"] == trend_sd(groups)


# --- distance to the nearest boundary and the knife-edge flag --------------------------------------


def test_the_distance_is_the_least_single_move_that_changes_the_verdict():
    # replicated at lo = 0.05 with sd 0.1: lo crossing 0 is 0.5 sd away; d_lo = -0.3 and d_hi = 0.02 with
    # the difference's sd 0.04: d_hi crossing 0 (-> smaller) is 0.5 sd away too; hi's moves change nothing
    # once lo > 0... except hi < 0, which is 0.35 / 0.1 = 3.5 sd away.
    limits = {"lo": 0.05, "hi": 0.35, "d_lo": -0.3, "d_hi": 0.02}
    sds = {"lo": 0.1, "hi": 0.1, "d_lo": 0.04, "d_hi": 0.04}

    def decide(lo, hi, d_lo, d_hi):
        return sized_verdict(lo, hi, d_lo, d_hi, 0.1)

    edges = {"lo": (0.0, -0.1, 0.1), "hi": (0.0, -0.1, 0.1), "d_lo": (0.0,), "d_hi": (0.0,)}
    assert decide(**limits) == "replicated"
    assert boundary_distance(decide, limits, sds, edges) == pytest.approx(0.5)
    limits["d_hi"] = 0.01  # now d_hi is nearer: 0.25 sd
    assert boundary_distance(decide, limits, sds, edges) == pytest.approx(0.25)


def test_a_verdict_near_its_boundary_is_flagged_and_a_far_one_is_not():
    rng = np.random.default_rng(11)
    b = rng.normal(100, 10, 200)
    far = decide_shift(b - 10 + rng.normal(0, 1, 200), b, 0.0, None, 0.05, 1, 0.05, sd_method="delta", knife_edge=1)
    assert far["verdict"] == "replicated" and not far["knife_edge"] and far["distance"] > 3
    # an effect whose lower limit sits 0.05 sd above 0: within z / sqrt(2 (n - 1)) = 0.14 sd
    a = rng.normal(95, 10, 200)
    e, sd = gap_effect(a, b, 0.0), delta_sd(a, b, 0.0)
    z = (e / sd) - 0.05
    near = decide_shift(a, b, 0.0, None, 0.05, 1, 0.01, z=z, sd_method="delta", knife_edge=1)
    assert near["verdict"] == "replicated" and near["distance"] == pytest.approx(0.05, abs=1e-6)
    assert near["knife_edge"]
    assert not decide_shift(a, b, 0.0, None, 0.05, 1, 0.01, z=z, sd_method="delta")["knife_edge"]  # v3: no flag


# --- the change rule with a margin relative to the base effect --------------------------------------


@pytest.mark.parametrize(
    "lo0, lo1, hi1, dlo, dhi, e0, verdict",
    [
        (-0.01, 0.1, 0.3, -0.05, 0.05, 0.2, "no base effect"),
        (0.1, 0.05, 0.15, -0.09, 0.09, 0.2, "unchanged"),  # inside +-0.1 = 0.5 x 0.2
        (0.1, 0.05, 0.15, -0.11, 0.09, 0.2, "inconclusive"),  # losing half is not excluded
        (0.1, -0.05, 0.09, -0.3, -0.01, 0.2, "vanished"),
        (0.1, -0.3, -0.01, -0.5, -0.2, 0.2, "reversed"),
        (0.1, 0.01, 0.2, -0.15, -0.01, 0.2, "weakened"),  # lo1 > 0: not vanished
        (0.1, 0.2, 0.6, 0.01, 0.3, 0.2, "strengthened"),
        (0.02, 0.0, 0.04, -0.04, 0.03, 0.04, "inconclusive"),  # v3's |Delta e| < 0.1 read this unchanged
        (0.1, math.nan, 0.2, -0.05, 0.05, 0.2, "inconclusive"),
    ],
)
def test_the_relative_change_rule_at_its_boundaries(lo0, lo1, hi1, dlo, dhi, e0, verdict):
    assert relative_verdict(lo0, lo1, hi1, dlo, dhi, e0, 0.5) == verdict


def _experiment(rng, n, mean_a, shift, noise):
    """One paired experiment: base arms a ~ N(mean_a, 20), b ~ N(100, 20); on the changed physics
    each run moves by noise (and a by shift): shift = 100 - mean_a loses the whole effect."""
    b0, a0 = rng.normal(100, 20, n), rng.normal(mean_a, 20, n)
    return a0, b0, a0 + shift + rng.normal(0, noise, n), b0 + rng.normal(0, noise, n)


@pytest.mark.slow
@pytest.mark.parametrize("event, noise", [("kept", 32.0), ("lost", 20.0)])
def test_the_printed_power_is_the_share_of_1000_simulated_experiments(event, noise):
    """The power ``relative_change`` prints for a verdict's own event (unchanged if the effect is
    kept, vanished or reversed if it is lost), at the design's sds, against the share of 1,000
    experiments of runs decided by the rule itself: within 0.05 (and not at 0 or 1, where any
    rule would agree)."""
    n, mean_a, z, rel = 100, 75.0, 2.5, 0.5
    shift = 0.0 if event == "kept" else 100.0 - mean_a
    rng = np.random.default_rng(13)
    big = 100_000
    sds = [s * math.sqrt(big / n) for s in change_sds(*_experiment(rng, big, mean_a, shift, noise), 0.0)]
    power = change_powers(1 - mean_a / 100, *sds, z, rel)[0 if event == "kept" else 1]
    wanted = ("unchanged",) if event == "kept" else ("vanished", "reversed")
    verdicts = [
        relative_change(*_experiment(rng, n, mean_a, shift, noise), 0.0, z, rel)["verdict"] for _ in range(1000)
    ]
    share = np.mean([v in wanted for v in verdicts])
    assert 0.15 < power < 0.85 and abs(power - share) < 0.05, (power, share)
    printed = relative_change(*_experiment(rng, n, mean_a, shift, noise), 0.0, z, rel)
    assert abs(printed["power_kept" if event == "kept" else "power_lost"] - power) < 0.2  # one experiment's own
