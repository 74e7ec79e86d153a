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
from tests import ROOT
from tests.cli import start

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
    proc = start(*args, "--out", str(out))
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
    proc = start(*args)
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


def _running(pids, title: str) -> bool:
    """Whether one of ``pids`` runs under the title ``title`` (Ray names a worker process by the
    task it runs: ``ray::run_one``, ``ray::IDLE``)."""
    for pid in pids:
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if f.read().startswith(title.encode()):
                    return True
        except OSError:
            continue
    return False


@pytest.mark.slow
def test_a_campaign_survives_losing_a_node_of_a_two_node_cluster(tmp_path, free_port):
    """A head and a second node (``ray start --address``), one CPU each; the second is killed
    (kill -9 of every process it started) while a run is in flight on it. The campaign finishes
    on the head, and its journal and table are those of local processes."""
    import json
    import os
    import shutil
    import tempfile

    from bqlmj._watchdog import descendants

    ray_cli = [sys.executable, "-c", "import sys; from ray.scripts.scripts import main; sys.exit(main())"]
    port = free_port()
    address = f"127.0.0.1:{port}"
    temp = tempfile.mkdtemp(prefix="r", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    nodes, t0 = [], time.time()

    def node(*args):  # a Ray node: the head or one joining it
        nodes.append(
            subprocess.Popen(
                [*ray_cli, "start", *args, "--num-cpus", "1", "--block"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )
        return nodes[-1]

    def alive(n, seconds, why, proc=None):  # wait until the cluster has n live nodes
        count = f"import ray; ray.init(address={address!r}, log_to_driver=False); "
        count += "print(sum(x['Alive'] for x in ray.nodes()))"
        while subprocess.run([sys.executable, "-c", count], capture_output=True, text=True).stdout.strip() != str(n):
            assert time.time() - t0 < seconds and (proc is None or proc.poll() is None), why
            time.sleep(1)

    def kill_tree(root):  # a machine going down: its workers are in process groups of their own
        for pid in [root, *descendants(root)]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def campaign(out, *extra):
        return [sys.executable, "-m", "analysis.robustness", "--quick", "--out", str(out), "--workers", "2", *extra]

    try:
        node("--head", "--port", str(port), "--include-dashboard", "false", "--temp-dir", temp)
        alive(1, 120, "the head did not come up")
        second = node("--address", address)
        alive(2, 180, "the second node did not join", second)
        out = tmp_path / "ray"
        p = subprocess.Popen(
            campaign(out, "--executor", "ray", "--ray-address", address),
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        while not _running(descendants(second.pid), "ray::run_one"):  # a run in flight there
            assert p.poll() is None and time.time() - t0 < 600, "no run reached the second node"
            time.sleep(0.01)
        kill_tree(second.pid)
        second.wait(timeout=30)
        journal = out / "runs.jsonl"
        cut = len(journal.read_text().splitlines()) if journal.exists() else 0
        assert p.wait(timeout=600) == 0, p.stderr.read()[-2000:]
    finally:
        for n in nodes:
            kill_tree(n.pid)
            n.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)
    assert cut < 24, "the node died after the campaign's last run"
    local = tmp_path / "local"
    assert subprocess.run(campaign(local), cwd=ROOT, capture_output=True, timeout=900).returncode == 0

    def runs(folder):
        rows = [json.loads(line) for line in (folder / "runs.jsonl").read_text().splitlines()]
        return sorted(
            json.dumps([r["cell"], r["run"], {k: v for k, v in r["row"].items() if k != "time_s"}]) for r in rows
        )

    def table(folder):
        return [line.rsplit(",", 1)[0] for line in (folder / "robustness.csv").read_text().splitlines()]

    assert len(runs(out)) == 24 and runs(out) == runs(local) and table(out) == table(local)
