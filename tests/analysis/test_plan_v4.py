"""Plan v4 as committed: its version and rule, the archived plan v3 beside it, the commit that froze
each, reports that read every number they print from the plan, and the committed journals
re-decided (no unflagged decided verdict moves with a bootstrap's seed)."""

import csv
import dataclasses
import subprocess

import pytest

from analysis import plan as planmod
from analysis.stats.confirmatory import obf_bounds
from tests import ROOT


# --- the reports read their numbers from the plan -----------------------------------------------------


def _scratch_plan(tmp_path, **test):
    text = planmod.PLAN.read_text()
    for key, value in test.items():
        old = next(line for line in text.splitlines() if line.startswith(f"{key} = "))
        text = text.replace(old, f"{key} = {value}", 1)
    path = tmp_path / "plan.toml"
    path.write_text(text)
    return planmod.load(path)


def test_the_report_prints_the_plans_alpha_and_looks(tmp_path):
    from analysis.confirm import how_to_read, table_lines, trend_lines

    plan = _scratch_plan(tmp_path, alpha=0.1, looks=2)
    text = how_to_read(plan)
    assert "1 - 0.1/m" in text and "each of 2 equal shares" in text and "0.05" not in text
    cid = next(c.id for c in plan.claims if c.family == "table6" and c.kind == "shift")
    row = {"id": cid, "family": "table6", "claim": "c", "b": "q", "m": 3, "looks": 2, "look": 1, "n": (10, 10)}
    row |= {"paper_a": 1.0, "paper_b": 2.0, "paper_e": 0.5, "effect": 0.4, "ci": (0.1, 0.7), "verdict": "replicated"}
    row |= {"mean_diff": -1.0, "distance": 0.1, "knife_edge": True}
    table = "\n".join(table_lines([row], {"table6": "t"}, plan))
    z = ", ".join(f"{v:.3g}" for v in obf_bounds(0.1 / 3, 2))
    assert "1 - 0.1/3, repeated at 2 looks" in table and z in table and "‡ knife-edge" in table
    assert "0.05" not in table
    assert "knife-edge" in "\n".join(trend_lines([{**row, "tau": 0.2, "n": 10}]))


def test_the_committed_plan_is_version_4_with_its_rule():
    plan = planmod.load()
    assert plan.doc["version"] == 4 and plan.sd == "delta" and plan.knife_edge == 1.0
    assert plan.rule["change_margin"] == 0.5
    for folder in (plan.doc["exploratory_runs"], *plan.doc["previous_run"].values()):
        assert (ROOT / "analysis" / folder / "claims.csv").is_file(), folder
    v3 = planmod.load(ROOT / "analysis" / "archive" / "plan-v3" / "plan.toml")
    assert v3.sha256 == "a75afd748b9526f50986207dd4df68345f116bcee2374d846b3a9fa7840fba8c"  # byte for byte
    assert [c.runs for c in v3.claims] == [c.runs for c in plan.claims]  # the counts are v3's


def test_frozen_in_follows_a_copy_to_the_commit_that_froze_it(tmp_path):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    git("config", "user.email", "a@b")
    git("config", "user.name", "a")
    (tmp_path / "plan.toml").write_text("version 1\n" * 20)
    git("add", ".")
    git("commit", "-qm", "freeze v1")
    first = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "plan.toml").write_text("version 1\n" * 20)
    (tmp_path / "plan.toml").write_text("version 2\n")
    git("add", ".")
    git("commit", "-qm", "archive v1, freeze v2")
    second = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    assert planmod.frozen_in(tmp_path / "old" / "plan.toml") == first
    assert planmod.frozen_in(tmp_path / "plan.toml") == second
    (tmp_path / "plan.toml").write_text("version 2, edited\n")
    assert planmod.frozen_in(tmp_path / "plan.toml") is None


# --- the committed journals, re-decided ---------------------------------------------------------------


def _with_test(plan, **kw):
    return dataclasses.replace(plan, doc={**plan.doc, "test": {**plan.test, **kw}})


@pytest.mark.slow
@pytest.mark.parametrize("physics, folder", [("equations", "report"), ("mujoco-native", "report/mujoco-native")])
def test_no_unflagged_decided_verdict_flips_under_20_bootstrap_seeds(physics, folder):
    """Each claim of a committed v4 run, re-decided from its journal at the look that decided it:
    by the plan's rule it is the committed verdict; with a bootstrap sd (v3's rule) at each of 20
    seeds, a decided verdict that is not flagged knife-edge never changes."""
    from analysis.confirm import Session, decide_claim
    from analysis.physics_delta import journal_store

    plan = planmod.load()
    out = ROOT / "analysis" / folder
    store = journal_store(out, physics, plan)
    committed = {r["id"]: r for r in csv.DictReader(open(out / "claims.csv"))}
    mine, boot = Session(plan, store.ctx, "confirmatory"), Session(_with_test(plan, sd="bootstrap"), store.ctx, "x")
    checked = 0
    for c in mine.claims():
        if c.kind != "shift":
            continue
        look = int(committed[c.id]["look"])
        r = decide_claim(mine, store, c, look)
        assert r["verdict"] == committed[c.id]["verdict"], c.id
        if r["verdict"] in ("replicated", "larger", "smaller", "no effect", "reversed") and not r["knife_edge"]:
            flips = {decide_claim(boot, store, c, look, boot_seed=k)["verdict"] for k in range(20)}
            assert flips == {r["verdict"]}, (c.id, flips)
            checked += 1
    assert checked >= 10
