"""The kinds of claim (analysis/confirm/kinds.py): one class each, the only place a kind is told apart."""

import math

from analysis import plan as planmod
from analysis.confirm import KINDS, TREND, kind


def test_every_kind_a_plan_may_declare_has_its_class_and_no_other():
    assert set(KINDS) == set(planmod.KINDS)
    assert all(k.name == name for name, k in KINDS.items())
    assert {kind(c).name for c in planmod.load().claims} == {"shift", "always"}  # the committed plan uses both


def test_a_shift_claim_is_looked_at_every_look_and_an_always_claim_once_at_the_last():
    assert [KINDS["shift"].draws(look, 3) for look in (1, 2, 3)] == [True, True, True]
    assert [KINDS["always"].draws(look, 3) for look in (1, 2, 3)] == [False, False, True]


def test_each_kind_writes_its_own_table_row():
    """A share with its exact interval and Fisher's p for "always"; e with its interval and the
    paper's se (starred where the se is our runs' proxy) for a shift."""
    base = {"paper_a": 1.0, "paper_b": 2.0, "paper_e": 0.5, "effect": 0.25, "ci": (0.1, 0.4), "b": "q"}
    paper, eff, diff, verdict = KINDS["always"].cells({**base, "n": (50, 50), "p": 0.5, "control_share": 0.2}, "v")
    assert paper == "1 / 2, every run of 50" and eff == "share at best 0.25 [0.1, 0.4] (Clopper-Pearson)"
    assert diff == "Fisher p 0.5" and verdict == "v; q reaches it in 0.2 of its runs"
    shift = {**base, "paper_sd": 0.125, "diff_ci": (-0.5, 0.25)}
    paper, eff, diff, verdict = KINDS["shift"].cells({**shift, "paper_sd_source": "the paper's Std."}, "v")
    assert (paper, eff, diff, verdict) == ("1 / 2, 0.5 ± 0.12", "0.25 [0.1, 0.4]", "[-0.5, 0.25]", "v")
    assert KINDS["shift"].cells({**shift, "paper_sd_source": "our runs' sd (proxy)"}, "v")[0].endswith("*")


def test_a_trend_needs_the_runs_of_its_power_or_of_the_plans_precision_whichever_is_more():
    plan = planmod.load()
    target = plan.test["precision"]
    r = {"runs_needed": 10, "z": 2.0, "sd": 0.5, "n": 100}  # half-width 1.0 at 100 runs
    assert TREND.needed(plan, r) == math.ceil(100 * (1.0 / target) ** 2) > 10
    assert TREND.needed(plan, {**r, "runs_needed": 10**9}) == 10**9
