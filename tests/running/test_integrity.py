"""Issue 13: results that cannot be mixed, lost or faked; no hangs, no leftover processes."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bqlmj._watchdog import descendants, wait_gone
from bqlmj.results import read_rows
from bqlmj.results import parse_rows
from bqlmj.train import main
from tests.cli import start, train


def wait_until(predicate, proc, limit=120.0, what="the condition"):
    t0 = time.time()
    while not predicate():
        assert proc.poll() is None, f"exited {proc.returncode} before {what}: {proc.stderr.read()[-2000:]}"
        assert time.time() - t0 < limit, f"no {what} within {limit} s"
        time.sleep(0.05)


def rows_in(out: Path) -> int:
    p = out / "runs.csv"
    return max(0, len(p.read_text().splitlines()) - 1) if p.exists() else 0


def leftovers(out: Path) -> list[str]:
    return [p.name for p in out.iterdir() if p.name.startswith(".")]


FAST = ["cliffwalk", "--method", "q", "sarsa", "--episodes", "20", "--no-record"]
SLOW = [
    "cartpole",
    "--method",
    "q",
    "--physics",
    "equations",
    "--episodes",
    "400",
    "--max-steps",
    "100000",
    "--no-record",
]


# --- 1. one writer per folder --------------------------------------------------------------


@pytest.mark.slow
def test_two_processes_on_one_folder(tmp_path):
    out = tmp_path / "run"
    first = start(*SLOW, "--runs", "2000", "--workers", "1", "--out", str(out))
    try:
        wait_until(lambda: (out / "summary.json").exists(), first, what="the first process's summary")
        second = train(*FAST, "--runs", "3", "--seed", "9", "--out", str(out), "--force")
        assert second.returncode == 2 and "being written by another bqlmj.train" in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
        resumed = train(*SLOW, "--runs", "2000", "--workers", "1", "--resume", str(out))
        assert resumed.returncode == 2 and "being written by another" in resumed.stderr
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(timeout=30)
    assert first.returncode == 130
    doc = json.loads((out / "summary.json").read_text())
    assert doc["task"] == "cartpole" and doc["seed"] == 0  # the second process wrote nothing
    assert all(r["method"] == "q" for r in parse_rows(out / "runs.csv"))


@pytest.mark.slow
def test_lock_is_released_when_the_holder_is_killed(tmp_path):
    out = tmp_path / "run"
    first = start(*SLOW, "--runs", "2000", "--workers", "1", "--out", str(out))
    wait_until(lambda: (out / "summary.json").exists(), first, what="the summary")
    first.kill()
    first.wait(timeout=10)
    from bqlmj.results import open_folder

    open_folder(out, force=False, resume=True).close()  # FolderBusy if the dead holder's lock were kept


# --- 2. resume trusts nothing ----------------------------------------------------------------

BASE = ["cliffwalk", "--method", "q", "sarsa", "--runs", "3", "--episodes", "10", "--workers", "1", "--no-record"]


@pytest.fixture
def finished(tmp_path):
    out = tmp_path / "run"
    assert main([*BASE, "--out", str(out)]) == 0
    return out


def _edit_rows(out, edit):
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    (out / "runs.csv").write_text("".join(edit(lines)))


def _with_cell(line, column, value):
    cells = line.rstrip("\n").split(",")
    cells[column] = value
    return ",".join(cells) + "\n"


CORRUPTIONS = {
    "a duplicated row": (lambda ls: ls + [ls[1]], "appears twice"),
    "run 50 of 3": (lambda ls: ls[:1] + [_with_cell(ls[1], 5, "50")] + ls[2:], "run 50 is outside 0..2"),
    "run -1": (lambda ls: ls[:1] + [_with_cell(ls[1], 5, "-1")] + ls[2:], "run -1 is outside"),
    "a foreign seed": (lambda ls: ls[:1] + [_with_cell(ls[1], 6, "7")] + ls[2:], "seed 7 is not this run's seed 0"),
    "an unknown method": (lambda ls: ls[:1] + [_with_cell(ls[1], 4, "bq-zzz")] + ls[2:], "method 'bq-zzz'"),
    "a value that is no number": (lambda ls: ls[:1] + [_with_cell(ls[1], 7, "abc")] + ls[2:], "not a number"),
    "wrong columns": (lambda ls: ["method,run,seed,LE\n"] + ls[1:], "line 1: columns"),
    "a truncated last line": (lambda ls: ls[:-1] + [ls[-1][:7]], "last line is cut off"),
    "a row with too few fields": (lambda ls: ls + ["q,1\n"], "fields, expected"),
    "another task's row": (
        lambda ls: ls[:1] + [_with_cell(ls[1], 0, "cartpole")] + ls[2:],
        "task 'cartpole' is not this run's 'cliffwalk'",
    ),
    "another physics' row": (lambda ls: ls[:1] + [_with_cell(ls[1], 1, "mujoco")] + ls[2:], "physics 'mujoco'"),
}


@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_resume_refuses_corrupt_rows(finished, name, capsys):
    edit, fragment = CORRUPTIONS[name]
    _edit_rows(finished, edit)
    capsys.readouterr()
    assert main([*BASE, "--resume", str(finished)]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and "runs.csv" in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize(
    "content,fragment", [("[]", "holds list"), ("null", "holds NoneType"), ("{", "not valid JSON")]
)
def test_resume_refuses_a_bad_summary(finished, content, fragment, capsys):
    (finished / "summary.json").write_text(content)
    capsys.readouterr()
    assert main([*BASE, "--resume", str(finished)]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1


def test_resume_refuses_runs_csv_as_a_folder(finished, capsys):
    (finished / "runs.csv").unlink()
    (finished / "runs.csv").mkdir()
    capsys.readouterr()
    assert main([*BASE, "--resume", str(finished)]) == 2
    assert "is not a file" in capsys.readouterr().err


def test_valid_rows_are_kept(finished):
    columns = (finished / "runs.csv").read_text().splitlines()[0].split(",")
    rows = read_rows(finished / "runs.csv", columns, {"q": 0, "sarsa": 1}, 3, 0)
    assert [(r["method"], r["run"]) for r in rows] == [
        ("q", 0),
        ("q", 1),
        ("q", 2),
        ("sarsa", 0),
        ("sarsa", 1),
        ("sarsa", 2),
    ]


# --- 3. no finished run lost, no temporary file left -----------------------------------------


@pytest.mark.slow
def test_sigint_while_fast_runs_finish_loses_nothing(tmp_path):
    args = ["cliffwalk", "--method", "all", "--runs", "300", "--episodes", "30", "--workers", "2", "--no-record"]
    whole = tmp_path / "whole"
    assert train(*args, "--out", str(whole)).returncode == 0
    for trial, delay in enumerate((0.0, 0.05, 0.1, 0.2, 0.35)):
        out = tmp_path / f"cut{trial}"
        proc = start(*args, "--out", str(out))
        wait_until(lambda: rows_in(out) > 0, proc, what="the first row")
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=60)[1]
        if proc.returncode == 0:  # finished before the signal
            continue
        assert proc.returncode == 130, err
        kept = parse_rows(out / "runs.csv")
        said = int(err.split("; ")[1].split(" of ")[0])  # "...; N of M runs finished in ..."
        assert said == len(kept) == json.loads((out / "summary.json").read_text())["finished_runs"]
        assert leftovers(out) == []
        assert train(*args, "--resume", str(out)).returncode == 0
        strip = lambda rows: [{k: v for k, v in r.items() if k != "time_s"} for r in rows]  # noqa: E731
        assert strip(parse_rows(out / "runs.csv")) == strip(parse_rows(whole / "runs.csv"))


# --- 4. the model as MuJoCo read it ----------------------------------------------------------


@pytest.mark.slow
def test_an_included_file_changed_under_resume_is_refused(tmp_path, capsys):
    from bqlmj.mujoco_backend import model_path

    text = model_path("mountain_car.xml").read_text()
    start_tag = text.index("<option")
    end_tag = text.index("</option>") + len("</option>")
    (tmp_path / "option.xml").write_text(f"<mujoco>{text[start_tag:end_tag]}</mujoco>")
    (tmp_path / "main.xml").write_text(text[:start_tag] + '<include file="option.xml"/>' + text[end_tag:])
    args = [
        "mountaincar",
        "--method",
        "q",
        "--runs",
        "1",
        "--episodes",
        "3",
        "--test-episodes",
        "1",
        "--physics",
        "mujoco",
        "--model-file",
        str(tmp_path / "main.xml"),
        "--workers",
        "1",
        "--no-record",
    ]
    out = tmp_path / "run"
    assert main([*args, "--out", str(out)]) == 0
    digest = json.loads((out / "summary.json").read_text())["models"][str(tmp_path / "main.xml")]
    assert set(digest["files"]) == {"main.xml", "option.xml"} and len(digest["compiled"]) == 64
    (tmp_path / "option.xml").write_text(
        (tmp_path / "option.xml")
        .read_text()
        .replace("<option", '<option gravity="0 0 -0.0026"', 1)
        .replace('gravity="0 0 -0.0025"', "", 1)
    )
    capsys.readouterr()
    assert main([*args, "--resume", str(out)]) == 2
    assert "configuration differs from the one there (models)" in capsys.readouterr().err


# --- 5. a full disk ----------------------------------------------------------------------------


@pytest.fixture
def tiny_disk(tmp_path):
    """A tmpfs of 256 KiB (root with mount rights only)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip() or p.returncode}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_disk_full_at_start_is_one_line_and_leaves_nothing(tiny_disk):
    with open(tiny_disk / "filler", "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"x" * 4096)
                fh.flush()
        except OSError:
            pass
    p = train(*FAST, "--runs", "2", "--out", str(tiny_disk / "run"))
    assert p.returncode == 2 and "No space left" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert (
        not (tiny_disk / "run").exists()
        or leftovers(tiny_disk / "run") == []
        and not (tiny_disk / "run" / "runs.csv").exists()
    )


@pytest.mark.slow
def test_a_disk_filling_mid_run_keeps_every_finished_row(tiny_disk):
    out = tiny_disk / "run"
    p = train(
        "cliffwalk",
        "--method",
        "all",
        "--runs",
        "2000",
        "--episodes",
        "5",
        "--workers",
        "2",
        "--no-record",
        "--out",
        str(out),
    )
    assert p.returncode == 1, p.stderr[-500:]
    last = p.stderr.strip().splitlines()[-1]
    assert "No space left" in last and "Traceback" not in p.stderr and "--resume" in last
    rows = parse_rows(out / "runs.csv")  # whole lines only
    assert 0 < len(rows) < 24000 and (out / "runs.csv").read_text().endswith("\n")
    assert leftovers(out) == []


@pytest.mark.slow
def test_a_disk_filling_during_the_recording_leaves_no_half_file(tiny_disk):
    out = tiny_disk / "run"
    p = train(
        "mountaincar",
        "--method",
        "q",
        "--runs",
        "1",
        "--episodes",
        "300",
        "--physics",
        "equations",
        "--workers",
        "1",
        "--out",
        str(out),
    )
    assert p.returncode == 1 and "recording could not be written whole" in p.stderr
    assert not (out / "episodes.rrd").exists() and leftovers(out) == []
    assert len(parse_rows(out / "runs.csv")) == 1


# --- 6.-8. hangs and exhaustion --------------------------------------------------------------


@pytest.mark.slow
def test_ctrl_c_ends_a_never_ending_episode_within_a_second(tmp_path):
    # Learning episodes of 2 steps leave Q at ~0 almost everywhere, so the greedy test from the
    # top-left cell walks north into the wall forever.
    # numba cannot be interrupted while it compiles: wait until the loop's machine code is
    # saved (a cache folder of its own, so it is compiled here), then for the loop to run.
    out, cache = tmp_path / "run", tmp_path / "kernels"
    proc = start(
        "cliffwalk",
        "--method",
        "q",
        "--runs",
        "1",
        "--episodes",
        "1",
        "--max-steps",
        "2",
        "--test-max-steps",
        str(10**12),
        "--workers",
        "1",
        "--no-record",
        "--out",
        str(out),
        env=dict(os.environ, BQLMJ_CACHE_DIR=str(cache)),
    )
    wait_until(lambda: list(cache.glob("__pycache__/*.run_phase-*.nbc")), proc, limit=300, what="the compiled loop")
    time.sleep(0.5)
    assert proc.poll() is None
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=30)
    assert proc.returncode == 130 and time.time() - t0 < 1.0, (proc.returncode, time.time() - t0)


def test_workers_are_capped_at_the_cpus(tmp_path):
    p = train(*FAST, "--runs", "3", "--workers", "1000", "--out", str(tmp_path / "run"))
    assert p.returncode == 0
    assert f"--workers 1000 capped at {min(len(os.sched_getaffinity(0)), 6)}" in p.stderr


def pool_workers(pid: int) -> set[int]:
    """The descendants of ``pid`` that are multiprocessing's spawned workers (not its resource
    tracker, which ends by itself once its pipe closes)."""
    out = set()
    for p in descendants(pid):
        try:
            if b"spawn_main" in open(f"/proc/{p}/cmdline", "rb").read():
                out.add(p)
        except OSError:
            pass
    return out


@pytest.mark.slow  # over 3 s (issue 34: the fast tier under 2 min)
@pytest.mark.parametrize("when", ["while the workers import", "while they run"])
def test_kill_9_leaves_no_worker_behind(tmp_path, when):
    """The workers hold PR_SET_PDEATHSIG from their first import (bqlmj/__init__.py), so the
    kernel kills them with train: killed while they are still importing (seconds under load,
    when the pool's initializer had not yet set it) or while they run, none outlives it. The
    bound is the kernel's delivery of SIGKILL, not the workers' own progress."""
    proc = start(*SLOW, "--runs", "2000", "--workers", "2", "--out", str(tmp_path / "run"))
    wait_until(lambda: len(pool_workers(proc.pid)) >= 2, proc, what="two workers")
    if when == "while they run":
        time.sleep(2.0)
    workers = pool_workers(proc.pid)
    proc.kill()
    proc.wait(timeout=10)
    left = wait_gone(workers, 2.0)
    assert not left, f"still running 2 s after kill -9: {left}"


def test_a_pool_worker_dies_with_its_parent_while_it_is_still_importing(tmp_path):
    """The parent starts its pool and is killed at once: its workers are then inside their first
    imports (about a second idle, seconds under load), long before the pool's initializer. They
    must die with it all the same (PR_SET_PDEATHSIG from bqlmj/__init__.py): gone within 0.5 s,
    where without the early request they lived on until their imports were done. (The pids go
    through a file: a pipe the workers inherit would hold the test until they end.)"""
    pids = tmp_path / "pids"
    code = (
        "import os, sys\n"
        "from bqlmj.executor import Executor\n"
        "ex = Executor(2)\n"
        "ex._start_pool()\n"
        f"open({str(pids)!r}, 'w').write(' '.join(str(p.pid) for p in ex.pool._pool))\n"
        "os.kill(os.getpid(), 9)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert p.wait(timeout=60) == -9
    workers = {int(x) for x in pids.read_text().split()}
    assert len(workers) == 2
    left = wait_gone(workers, 0.5)
    assert not left, f"still running 0.5 s after their parent's kill -9: {left}"


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("runs", "3", "summary.json's runs must be a whole number"),
        ("runs", None, "summary.json's runs must be a whole number"),
        ("config", 5, "summary.json's config must be a table of methods"),
        ("task", ["cliffwalk"], "summary.json's task must be a task's name"),
        ("task", "pendulum", "names the task 'pendulum', which is not one of bqlmj's"),
        ("seed", True, "summary.json's seed must be a whole number"),
    ],
)
def test_load_names_the_file_and_the_value_of_a_hand_edited_summary(finished, key, value, fragment):
    """load() on a summary.json whose runs is a string or null, config an int, task a list or
    unknown raised TypeError or ValueError naming no file; now BadResults (a ValueError) in one
    line naming the folder and the value."""
    pytest.importorskip("pandas")
    from bqlmj.results import BadResults, load

    doc = json.loads((finished / "summary.json").read_text())
    (finished / "summary.json").write_text(json.dumps({**doc, key: value}))
    with pytest.raises(BadResults) as e:
        load(finished)
    assert fragment in str(e.value) and str(finished) in str(e.value) and "\n" not in str(e.value), str(e.value)


def _curves(out, edit):
    lines = (out / "curves.csv").read_bytes().splitlines(keepends=True)
    (out / "curves.csv").write_bytes(b"".join(edit(lines)))


CURVE_DAMAGE = {
    "a number cut in the last line": (lambda ls: ls[:-1] + [ls[-1][:-3]], "the last line is cut off"),
    "two files mixed": (lambda ls: ls + ls[1:], "a run's episodes are 0, 1, 2, ... once each"),
    "negative steps": (lambda ls: ls[:1] + [b"q,0,0,-5\n"] + ls[2:], "steps '-5' is not a whole number >= 0"),
    "float steps": (lambda ls: ls[:1] + [b"q,0,0,5.5\n"] + ls[2:], "steps '5.5' is not a whole number >= 0"),
    "a run out of range": (lambda ls: ls + [b"q,7,0,3\n"], "method 'q' run 7 has no row in runs.csv"),
    "a method not in runs.csv": (lambda ls: ls + [b"esl,0,0,3\n"], "method 'esl' run 0 has no row in runs.csv"),
    "empty": (lambda ls: [], "line 1: columns ''"),
    "garbage": (lambda ls: [b"garbage\n"], "line 1: columns 'garbage'"),
    "binary": (lambda ls: [b"\x00\xff\xfe\x01\n"], "line 1: columns"),
    "a wrong header": (lambda ls: [b"method,run,steps\n"] + ls[1:], "line 1: columns 'method,run,steps'"),
    "an extra column": (lambda ls: ls[:1] + [ls[1].rstrip(b"\n") + b",9\n"] + ls[2:], "line 2: 5 fields, expected 4"),
}


@pytest.mark.parametrize("name", list(CURVE_DAMAGE))
def test_load_curves_checks_the_file_against_the_folder(finished, name):
    """load_curves validated nothing: a cut number, two files mixed, negative steps, runs or methods
    the folder has no row of returned frames, silently wrong; empty, garbage, binary, wrong-header
    or extra-column files raised pandas' errors naming no file. Now BadResults, one line, naming
    curves.csv (and its line)."""
    pytest.importorskip("pandas")
    from bqlmj.results import BadResults, load_curves

    whole = load_curves(finished)
    assert len(whole) > 0 and (whole.groupby(["method", "run"]).episode.diff().dropna() == 1).all()
    edit, fragment = CURVE_DAMAGE[name]
    _curves(finished, edit)
    with pytest.raises(BadResults) as e:
        load_curves(finished)
    message = str(e.value)
    assert fragment in message and "curves.csv" in message and "\n" not in message, message


ORPHANING_DRIVER = """
import os, subprocess, sys, time
watchdog = subprocess.Popen(
    [sys.executable, "-m", "bqlmj._watchdog", str(os.getpid())], stdin=subprocess.PIPE, text=True,
    start_new_session=True,
)
# A opens a process group of its own and starts B in it, then exits: B lives on, reparented out of
# the driver's tree, as Ray's agents do when the raylet goes first
a = subprocess.Popen(
    [sys.executable, "-c", "import os, subprocess, sys, time; os.setpgid(0, 0); "
     "b = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)']); "
     "print(b.pid, flush=True); time.sleep(1.5)"],
    stdout=subprocess.PIPE, text=True,
)
print(a.stdout.readline().strip(), flush=True)
a.wait()
print("orphaned", flush=True)
time.sleep(600)
"""


def test_the_watchdog_kills_a_descendant_orphaned_before_the_driver_dies():
    """The watchdog kills every descendant it saw (the same process still: its start time) and
    their process groups, not just the last look's: a process reparented out of the driver's
    tree before the kill (Ray's DashboardAgent and RuntimeEnvAgent, whose raylet went first,
    outlived a kill -9 by 80-90 s at load 6-8) is gone too. It survived before."""
    driver = subprocess.Popen([sys.executable, "-c", ORPHANING_DRIVER], stdout=subprocess.PIPE, text=True)
    try:
        b = int(driver.stdout.readline())
        assert driver.stdout.readline().strip() == "orphaned"
        assert b not in descendants(driver.pid)  # out of the tree, still running
        assert wait_gone({b}, 0.1) == {b}
        driver.kill()
        driver.wait(timeout=10)
        assert not wait_gone({b}, 10.0), "the orphaned descendant outlived the driver's kill -9"
    finally:
        driver.kill()
        try:
            os.kill(b, signal.SIGKILL)
        except (NameError, ProcessLookupError):
            pass
