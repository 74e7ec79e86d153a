"""The train command: help, bad input, tiny runs, and determinism across --workers."""

import csv
import json

import pytest

from bqlmj.train import main
from tests import ROOT
from tests.cli import train


def test_help_documents_options():
    p = train("--help")
    assert p.returncode == 0
    for opt in (
        "--method",
        "--runs",
        "--seed",
        "--out",
        "--workers",
        "--physics",
        "--alpha",
        "--gamma-b",
        "--t-decay",
        "--q-init",
    ):
        assert opt in p.stdout


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["cartpol"], "invalid choice"),
        (["cartpole", "--method", "foo"], "unknown method 'foo'"),
        (["cartpole", "--alpha", "0"], "alpha must be in (0, 1]"),
        (["cartpole", "--alpha", "1.5"], "alpha must be in (0, 1]"),
        (["cartpole", "--gamma", "-0.1"], "gamma must be in [0, 1]"),
        (["cartpole", "--gamma-b", "2"], "gamma_b must be in [0, 1]"),
        (["cartpole", "--t0", "0"], "t0 must be > 0"),
        (["cartpole", "--t-min", "-1"], "t_min must be > 0"),
        (["cartpole", "--runs", "0"], "--runs must be in 1.."),
        (["cliffwalk", "--runs", str(10**9)], "at most 1,000,000 runs"),
        (["cartpole", "--seed", "-1"], "--seed must be in 0..2**63-1"),
        (["cartpole", "--episodes", str(10**30)], "episodes must be an integer in 1..10,000,000"),
        (["cartpole", "--max-steps", str(10**30)], "max_steps must be an integer in 1..10,000,000"),
        (["cliffwalk", "--test-max-steps", "-1"], "test_max_steps must be in 0.."),
        (["cartpole", "--out", ""], "--out: must name a folder"),
        (["cartpole", "--record-every", "0"], "--record-every must be >= 1"),
        (["cartpole", "--record-every", "-1"], "--record-every must be >= 1"),
        (["cartpole", "--record-runs", "-1"], "--record-runs must be >= 0"),
        (["cartpole", "--out", "x" * 300], "cannot be written: File name too long"),
        (["mountaincar", "--integrator", "semi-implicit"], "integrator is a setting of the cart-pole balancing"),
        (["cliffwalk", "--test-policy", "random"], "--test-policy: invalid choice"),
        (["cartpole", "--alpha", "abc"], "expected float"),
        (["cartpole", "--alpha", "nan"], "finite"),
        (["cliffwalk", "--physics", "mujoco"], "no physics"),
        (["cartpole", "--physics", "bullet"], "invalid choice"),
        (["cartpole", "--out", "/proc/forbidden"], "cannot be written"),
    ],
)
def test_bad_input_one_line_exit_2(args, fragment, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "runs").exists() and not list(tmp_path.iterdir())  # nothing written anywhere


def test_out_is_a_file_or_holds_results(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["cliffwalk", "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err


TINY = {
    "cliffwalk": ["--episodes", "30", "--method", "q", "bq-esl"],
    "mountaincar": ["--episodes", "10", "--test-episodes", "3", "--method", "sarsa", "bq-q"],
    "cartpole": ["--episodes", "30", "--max-steps", "300", "--method", "q", "bq-sa-q"],
}
LABELS = ["task", "physics", "preset", "variant"]  # the run's own, on every row
COLUMNS = {
    "cliffwalk": [*LABELS, "method", "run", "seed", "LE", "cumulative", "TS", "success", "P_steps", "time_s"],
    "mountaincar": [*LABELS, "method", "run", "seed", "LE", "cumulative", "TLE", "success", "time_s"],
    "cartpole": [*LABELS, "method", "run", "seed", "trials", "failed", "steps", "time_s"],
}


def rows_without_time(path):
    with open(path) as fh:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(fh)]


@pytest.mark.slow
@pytest.mark.parametrize("task", list(TINY))
def test_tiny_run_writes_both_files_same_for_any_workers(task, tmp_path):
    outs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        p = train(task, *TINY[task], "--runs", "3", "--seed", "4", "--workers", workers, "--out", str(out))
        assert p.returncode == 0, p.stderr
        with open(out / "runs.csv") as fh:
            assert next(csv.reader(fh)) == COLUMNS[task]
        summary = json.loads((out / "summary.json").read_text())
        assert set(summary["methods"]) == set(TINY[task][TINY[task].index("--method") + 1 :])
        assert all(c["task"] == task for c in summary["config"].values())
        assert all(summary["methods"][m]["runs"] == 3 for m in summary["methods"])
        assert "mean" in p.stdout or "±" in p.stdout
        outs.append(rows_without_time(out / "runs.csv"))
    assert outs[0] == outs[1] and len(outs[0]) == 6


@pytest.mark.slow
def test_existing_results_are_refused_without_force(tmp_path):
    args = ["cliffwalk", *TINY["cliffwalk"], "--runs", "1", "--workers", "1", "--out", str(tmp_path)]
    assert train(*args).returncode == 0
    p = train(*args)
    assert p.returncode == 2 and "already holds results" in p.stderr
    assert train(*args, "--force").returncode == 0


def test_help_names_every_option_with_its_real_default():
    """Every setting the cart-pole reads (the run's, its protocol's, the methods'), with its default;
    the other tasks' own settings are left out."""
    from bqlmj import tasks
    from bqlmj.config import default_config, settings

    p = train("cartpole", "--help")
    assert p.returncode == 0
    text = " ".join(p.stdout.split())
    assert "(default: None)" not in text
    assert "--runs RUNS runs per method (default: 8)" in text  # what a bare `train cartpole` runs
    owned = tasks.own_settings()
    for s in settings().values():
        if s.name in owned and "cartpole" not in owned[s.name][1]:
            assert f"--{s.name.replace('_', '-')} " not in text, s.name
        elif s.name not in ("physics", "preset"):
            assert f"--{s.name.replace('_', '-')}" in text and " ".join(s.describe().split()) in text, s.name
    t0 = default_config("cartpole", "sarsa").t0, default_config("cartpole", "bq-sarsa").t0
    assert f"(default: {t0[0]!r})" in text and t0[0] == t0[1]


@pytest.mark.slow  # over 3 s (issue 34: the fast tier under 2 min)
def test_the_summary_says_what_each_metric_means(tmp_path):
    from bqlmj import tasks

    p = train("cliffwalk", *TINY["cliffwalk"], "--runs", "1", "--workers", "1", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    for metric, meaning in tasks.get("cliffwalk").protocol.meanings.items():
        assert f"  {metric:<12}{meaning.format(test_max_steps=40)}" in p.stdout


@pytest.mark.slow
def test_the_legend_says_the_runs_own_counts(tmp_path):
    p = train(
        "mountaincar",
        "--method",
        "q",
        "--runs",
        "1",
        "--episodes",
        "3",
        "--test-episodes",
        "2",
        "--no-record",
        "--out",
        str(tmp_path / "mc"),
    )
    assert "share of the 2 test episodes reaching the goal" in p.stdout and "40 test" not in p.stdout
    p = train(
        "cartpole",
        "--method",
        "q",
        "--runs",
        "1",
        "--episodes",
        "30",
        "--max-steps",
        "500",
        "--no-record",
        "--out",
        str(tmp_path / "cp"),
    )
    assert "the first that balances 500 steps (30: none did)" in p.stdout


def test_the_readme_shows_the_line_ci_runs():
    root = ROOT
    ci = (root / ".ci" / "test.sh").read_text().strip()
    readme = (root / "README.md").read_text().split("```")[1].strip().splitlines()
    assert readme[1] == ci and readme[0].endswith("python -m bqlmj.train cartpole")
    assert "test.sh" in (root / ".ci" / "run").read_text()


def test_the_python_call_runs_what_train_runs(tmp_path):
    """bqlmj.train.run: the same runs as the command line with the same options (every metric but
    the wall time), its bad input the command line's line as a ValueError, nothing written."""
    from bqlmj.train import run

    sweep = run("cliffwalk", methods=["q", "bq-q"], runs=3, out=tmp_path / "api", episodes=20, t_decay=0.97)
    p = train(
        "cliffwalk",
        "--method",
        "q",
        "bq-q",
        "--runs",
        "3",
        "--episodes",
        "20",
        "--t-decay",
        "0.97",
        "--no-record",
        "--out",
        str(tmp_path / "cli"),
    )
    assert p.returncode == 0, p.stderr
    from bqlmj.results import load, load_curves

    api, cli = sweep.frame.drop(columns="time_s"), load(tmp_path / "cli").drop(columns="time_s")
    assert api.equals(cli) and len(api) == 6
    assert [r["run"] for r in sweep.rows] == [0, 1, 2, 0, 1, 2] and not (tmp_path / "api" / "episodes.rrd").exists()
    assert sweep.curves.equals(load_curves(tmp_path / "cli"))
    for kwargs, line in (
        (dict(runs=0), "--runs must be in 1.."),
        (dict(bogus=1), "unrecognized arguments: --bogus 1"),
        (dict(force="yes"), "force takes True or False"),
    ):
        with pytest.raises(ValueError, match=line):
            run("cliffwalk", out=tmp_path / "bad", **kwargs)
    assert not (tmp_path / "bad").exists()
