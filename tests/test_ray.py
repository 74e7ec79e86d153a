"""Runs on a local Ray instance (2 CPUs): the same rows as local processes, faults reported,
interruption and --resume."""

import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("ray")

from bqlmj.results import parse_rows
from bqlmj.train import main  # noqa: E402

SWEEP = ["cliffwalk", "--method", "q", "bq-esl", "--runs", "4", "--episodes", "40", "--no-record", "--workers", "2"]


def no_time(path):
    return [{k: v for k, v in r.items() if k != "time_s"} for r in parse_rows(path)]


@pytest.mark.slow
def test_ray_sweep_equals_local(tmp_path):
    assert main([*SWEEP, "--executor", "ray", "--out", str(tmp_path / "ray")]) == 0
    assert main([*SWEEP, "--out", str(tmp_path / "local")]) == 0
    assert no_time(tmp_path / "ray" / "runs.csv") == no_time(tmp_path / "local" / "runs.csv")


@pytest.mark.slow
def test_ray_failing_task_is_reported_with_run_and_seed(tmp_path, capsys):
    code = main(
        [
            "cliffwalk",
            "--method",
            "sarsa",
            "--runs",
            "2",
            "--workers",
            "2",
            "--executor",
            "ray",
            "--t0",
            "1e-320",
            "--t-min",
            "1e-320",
            "--seed",
            "7",
            "--no-record",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "failed twice on Ray" in err and "(seed 7)" in err and "non-finite temperature" in err


@pytest.mark.slow
def test_ray_sigint_keeps_finished_runs_and_resume_completes(tmp_path):
    args = [
        "cartpole",
        "--method",
        "q",
        "--runs",
        "30",
        "--physics",
        "mujoco",
        "--episodes",
        "200",
        "--max-steps",
        "5000",
        "--executor",
        "ray",
        "--workers",
        "2",
        "--no-record",
    ]
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bqlmj.train", *args, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.time()
    while not ((out / "runs.csv").exists() and len((out / "runs.csv").read_text().splitlines()) > 2):
        assert proc.poll() is None and time.time() - t0 < 300, proc.stderr.read() if proc.poll() else "slow"
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode == 130, proc.stderr.read()[-3000:]
    kept = parse_rows(out / "runs.csv")
    assert 2 <= len(kept) < 30
    assert main([*args, "--resume", str(out)]) == 0
    final = parse_rows(out / "runs.csv")
    assert len(final) == 30 and [r for r in final if r["run"] in {k["run"] for k in kept}] == kept


def test_ray_address_needs_ray_executor(capsys, tmp_path):
    assert main(["cliffwalk", "--ray-address", "auto", "--out", str(tmp_path / "o")]) == 2
    assert "--ray-address goes with --executor ray" in capsys.readouterr().err


def test_unreachable_ray_address_is_one_line_before_any_file(tmp_path, capsys):
    out = tmp_path / "o"
    assert (
        main(["cliffwalk", "--executor", "ray", "--ray-address", "127.0.0.1:1", "--runs", "1", "--out", str(out)]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert "cannot start or join the Ray cluster at 127.0.0.1:1" in err and len(err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_kill_9_tears_down_the_local_ray_instance(tmp_path):
    from bqlmj._watchdog import descendants, wait_gone

    args = [
        "cartpole",
        "--method",
        "q",
        "--runs",
        "200",
        "--physics",
        "equations",
        "--episodes",
        "400",
        "--executor",
        "ray",
        "--workers",
        "2",
        "--no-record",
        "--out",
        str(tmp_path / "run"),
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "bqlmj.train", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    t0 = time.time()
    while not (tmp_path / "run" / "summary.json").exists():
        assert proc.poll() is None and time.time() - t0 < 300, proc.stderr.read() if proc.poll() else "slow"
        time.sleep(0.2)
    seen, since = set(), time.time()  # until Ray is up: the watchdog, raylet, GCS, workers... unchanged for 2 s
    while len(seen) < 3 or time.time() - since < 2.0:
        assert proc.poll() is None and time.time() - t0 < 300, "Ray's processes did not start"
        now = set(descendants(proc.pid))
        if now != seen:
            seen, since = now, time.time()
        time.sleep(0.2)
    ray_processes = descendants(proc.pid)
    proc.kill()
    proc.wait(timeout=10)
    left = wait_gone(ray_processes, 15.0)  # a loaded machine takes its time to tear down Ray's processes
    assert not left, f"still running 15 s after kill -9: {left}"
