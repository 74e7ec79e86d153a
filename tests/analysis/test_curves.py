"""Learning curves in curves.csv: one line per learning episode, consistent with runs.csv,
and whole after a resume."""

import pytest

from bqlmj.results import load, load_curves
from tests.cli import train_ok as train

ARGS = ["cartpole", "--method", "q", "bq-q", "--runs", "3", "--episodes", "40", "--no-record", "--workers", "2"]


@pytest.mark.slow
def test_curves_agree_with_the_runs_and_survive_a_resume(tmp_path):
    whole = tmp_path / "whole"
    train(*ARGS, "--out", str(whole))
    runs, curves = load(whole), load_curves(whole)
    per_run = (
        curves.groupby(["method", "run"]).steps.agg(["size", "sum"]).reset_index().merge(runs, on=["method", "run"])
    )
    assert len(per_run) == 6 and (per_run["size"] == per_run.trials).all() and (per_run["sum"] == per_run.steps).all()
    assert (
        curves.groupby(["method", "run"]).episode.apply(list)
        == curves.groupby(["method", "run"]).episode.apply(lambda e: list(range(len(e))))
    ).all()
    # an interrupted folder: the last run's row never reached runs.csv, its curve did
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "summary.json").write_text((whole / "summary.json").read_text())
    lines = (whole / "runs.csv").read_text().splitlines(keepends=True)
    (cut / "runs.csv").write_text("".join(lines[:-1]))
    (cut / "curves.csv").write_text((whole / "curves.csv").read_text())
    train(*ARGS, "--resume", str(cut))
    assert load_curves(cut).equals(curves)  # the orphan dropped, the run's curve written once
