"""The analysis tools as hardened as train: a bad plan, ledger, journal or folder is one line and
exit 2 before any run; two sessions cannot share an --out; a full disk is one line (exit 1)."""

import errno
import json
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import plan as planmod
from tests import ROOT


def _edited(tmp_path, old, new, count=1) -> Path:
    text = planmod.PLAN.read_text()
    assert old in text, old
    path = tmp_path / "plan.toml"
    path.write_text(text.replace(old, new, count))
    return path


BAD = [
    ("alpha = 0.05", "alpha = nan", "[test] alpha must be a number in (0, 1)"),
    ("n_boot = 2000", "n_boot = -5", "[test] n_boot must be a whole number >= 100"),
    ("margin = 0.1 ", "# margin = 0.1 ", "[rule] margin is missing"),
    ("looks = 3", "looks = 0", "[test] looks must be a whole number in 1..10"),
    ("paper_a = 31.096", 'paper_a = "abc"', "paper_a must be a number"),
    ('a = "bq-q"\nb = "q"', 'a = "dqn"\nb = "q"', "method 'dqn' is not one of bqlmj's"),
    ('task = "cliffwalk"\nrows = ["eql"', 'task = "pendulum"\nrows = ["eql"', "its task must be one of"),
    ('physics = ["equations", "mujoco-native"]', 'physics = ["equations", "bullet"]', "physics 'bullet' is not one of"),
    ("mujoco_cost = { mountaincar = 15.0", "mujoco_cost = { mountaincar = -1.0", "mujoco_cost must map tasks"),
]


@pytest.mark.parametrize("old,new,message", BAD)
def test_the_plans_values_are_checked_before_any_run(tmp_path, old, new, message):
    path = _edited(tmp_path, old, new)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        planmod.load(path)


@pytest.mark.parametrize(
    "v, closed, integer, ok",
    [
        (0, (True, True), False, True),
        (0, (False, True), False, False),  # open below: the bound itself is out
        (1, (False, True), False, True),
        (1, (False, False), False, False),
        (0.5, (True, True), True, False),  # a whole number asked
        (True, (True, True), True, False),  # a bool is no number
        (None, (True, True), False, False),  # missing
        (2, (True, True), False, False),
    ],
)
def test_a_studys_test_numbers_are_checked_at_each_bound_as_declared(v, closed, integer, ok):
    """The one check of the variant study's and the survival campaign's [test] numbers, at both
    bounds of [0, 1] open or closed; its message shows the interval with its brackets."""
    seen = []
    planmod.check_numbers({"x": v}, [("x", 0, 1, integer, closed)], lambda good, what: seen.append((good, what)))
    ((good, what),) = seen
    assert good == ok
    brackets = "[("[not closed[0]] + "0, 1" + "])"[not closed[1]]
    assert what == f"[test] x must be {'a whole number' if integer else 'a number'} in {brackets}, got {v!r}"


@pytest.mark.parametrize("tool", ["analysis.confirm", "analysis.calibrate"])
def test_a_bad_plan_is_one_line_and_exit_2_for_every_tool(tmp_path, tool):
    path = _edited(tmp_path, 'task = "cliffwalk"\nrows = ["eql"', 'task = "pendulum"\nrows = ["eql"')
    p = subprocess.run(
        [sys.executable, "-m", tool, "--plan", str(path), "--quick", "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "pendulum" not in p.stdout
    assert "its task must be one of" in p.stderr and not (tmp_path / "out").exists()


def test_a_ledger_that_is_not_a_ledger_gets_no_row(tmp_path, capsys):
    from analysis.confirm import main

    readme = tmp_path / "README.md"
    readme.write_text("# a project\n\nnot a ledger\n")
    before = readme.read_bytes()
    assert main(["--quick", "--out", str(tmp_path / "out"), "--ledger", str(readme)]) == 2
    err = capsys.readouterr().err
    assert "is not a ledger" in err and len(err.strip().splitlines()) == 1
    assert readme.read_bytes() == before and not (tmp_path / "out").exists()


def test_against_a_folder_without_claims_is_refused(tmp_path, capsys):
    from analysis.confirm import main

    assert main(["--quick", "--out", str(tmp_path / "out"), "--against", str(tmp_path / "nowhere")]) == 2
    assert "holds no claims.csv" in capsys.readouterr().err


def test_two_sessions_cannot_share_an_out(tmp_path):
    """While one process holds --out (as a running analysis.confirm does), another is refused."""
    from analysis.campaign import lock_out

    out = tmp_path / "out"
    out.mkdir()
    assert lock_out(out, "test")
    p = subprocess.run(
        [sys.executable, "-m", "analysis.confirm", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert p.returncode == 2 and "is being written by another process" in p.stderr
    assert not (out / "runs.jsonl").exists() and not (out / "ledger.csv").exists()


def test_a_journal_line_that_is_not_a_run_is_refused_on_resume(tmp_path, capsys):
    from analysis.confirm import main

    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.sha256").write_text(planmod.load().sha256 + "\n")
    (out / "runs.jsonl").write_text('{"note": "not a run"}\n{"cell": ["cliffwalk"], "run": 0}\n')
    assert main(["--quick", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "line 1 is not a run's entry" in err and len(err.strip().splitlines()) == 1


def test_a_damaged_compact_journal_is_refused_on_resume(tmp_path, capsys):
    from analysis.confirm import main

    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.sha256").write_text(planmod.load().sha256 + "\n")
    (out / "runs.jsonl.gz").write_bytes(b"\x1f\x8b\x08\x00 cut short")
    assert main(["--quick", "--out", str(out), "--resume"]) == 2
    assert "is not a whole gzip journal" in capsys.readouterr().err


def test_a_full_disk_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    from analysis import common
    from analysis.confirm import main

    def full(path, text):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(common, "atomic_write", full)  # every atomic write, wherever it is called from
    assert main(["--quick", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "plan.sha256" in err[0]


def test_the_committed_plan_passes_the_checks_ci_runs():
    plan = planmod.load()
    assert plan.physics == ("equations", "mujoco-native") and plan.looks == 3
    assert json.loads(json.dumps(plan.doc["test"]))["mujoco_budget_cpu_hours"] > 0


@pytest.mark.slow
def test_the_readmes_quick_line_leaves_a_fresh_clone_clean(tmp_path):
    """README's smoke test, python -m analysis.confirm --quick, run in a fresh clone of the
    committed tree: it writes only into its ignored scratch folder."""
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True, timeout=120)
    readme = (clone / "README.md").read_text()
    assert "python -m analysis.confirm --quick" in readme
    p = subprocess.run(
        [sys.executable, "-m", "analysis.confirm", "--quick", "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=clone,
        env={**__import__("os").environ, "PYTHONPATH": str(clone)},
    )
    assert p.returncode == 0, p.stderr[-1500:]
    assert (clone / "confirm-quick" / "REPRODUCTION.md").exists()
    status = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True, cwd=clone).stdout
    assert status == "", status


# --- a campaign never restarts on a damaged journal (hostile round 5) -----------------------------


def _resumable(tmp_path, session: str | None = None, journal: bytes | None = None) -> Path:
    """A quick confirm folder as a clone has it: the plan's stamp, and the given session.json and
    compact journal."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.sha256").write_text(planmod.load().sha256 + "\n")
    if session is not None:
        (out / "session.json").write_text(session)
    if journal is not None:
        (out / "runs.jsonl.gz").write_bytes(journal)
    return out


def test_an_emptied_compact_journal_is_refused_not_read_as_no_runs(tmp_path, capsys):
    """A 0-byte runs.jsonl.gz (and a whole gzip of no runs) in a folder whose session.json kept 758
    runs: resume stops in one line; it used to say "resuming: 0 finished runs" and start anew."""
    import gzip

    from analysis.confirm import main

    session = json.dumps({"parts": [{"start": "x", "ended": "interrupted", "runs_made": 758}], "runs": 758})
    for journal in (b"", gzip.compress(b"")):
        out = _resumable(tmp_path, session, journal)
        assert main(["--quick", "--out", str(out), "--resume"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "holds 0 runs, but" in err[0] and "records 758" in err[0], err
        assert not (out / "runs.jsonl").exists() or not (out / "runs.jsonl").read_text()  # no run was made
        import shutil

        shutil.rmtree(out)


@pytest.mark.parametrize("text", ["garbage{", "[1, 2]", '{"parts": 3, "runs": 1}', '{"parts": []}'])
def test_a_garbage_session_json_is_one_line_on_resume(tmp_path, capsys, text):
    from analysis.confirm import main

    out = _resumable(tmp_path, text)
    assert main(["--quick", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a campaign's session.json" in err[0], err


def test_journal_rows_of_another_seed_are_refused_on_resume(tmp_path, capsys):
    """Another plan's runs under this plan's stamp: their rows carry another seed."""
    import gzip

    from analysis.confirm import main

    row = {"cell": ["cliffwalk", "q", "equations", []], "run": 0, "row": {"seed": 12345, "LE": 1.0}}
    out = _resumable(tmp_path, None, gzip.compress((json.dumps(row) + "\n").encode()))
    assert main(["--quick", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a run of seed 12345, not this session's" in err[0], err


def test_a_variant_study_whose_base_folder_is_missing_stops_before_any_run(tmp_path, capsys):
    """robustness with a base folder that does not exist used to read it as a base of no runs and
    re-run the whole base campaign (1,854 runs before it was stopped)."""
    from analysis import robustness as rob

    text = rob.PLAN.read_text().replace('base = "report/mujoco-native"', 'base = "report/nowhere"', 1)
    assert 'base = "report/nowhere"' in text
    (tmp_path / "robustness.toml").write_text(text)
    (tmp_path / "plan.toml").write_bytes((rob.PLAN.parent / "plan.toml").read_bytes())
    out = tmp_path / "out"
    assert rob.main(["--plan", str(tmp_path / "robustness.toml"), "--out", str(out), "--allow-unfrozen"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "report/nowhere holds no compact journal" in err[0], err
    assert not (out / "runs.jsonl").exists()


# --- findings --write never writes through a malformed page ----------------------------------------

GOOD_DOC = "# physics\n\n<!-- variants:start -->\nold\n<!-- variants:end -->\n"


@pytest.mark.parametrize(
    "readme, doc, message",
    [
        ("# a\n<!-- findings:end -->\n<!-- findings:start -->\n", GOOD_DOC, "comes before its"),
        ("# a\n<!-- findings:start -->\nx\n", GOOD_DOC, "once each (it holds them 1 and 0 times)"),
        ("# a\n<!-- findings:start -->\n<!-- findings:end -->\n<!-- findings:end -->\n", GOOD_DOC, "1 and 2 times"),
        ("# a\n<!-- findings:start -->\n<!-- findings:end -->\n", "# physics, no markers\n", "0 and 0 times"),
        ("# a\n<!-- findings:start -->\n<!-- findings:end -->\n", "# p\n<!-- variants:start -->\n", "1 and 0 times"),
    ],
)
def test_findings_write_refuses_a_page_whose_markers_are_missing_doubled_or_out_of_order(
    tmp_path, capsys, readme, doc, message
):
    """A 63-byte README whose end marker came before its start became 405,951 bytes (the block
    written between every character), rc 0; a physics page without its markers was skipped
    silently, with its start marker only a traceback. Now: one line, exit 2, both pages untouched."""
    from analysis.findings import main

    pages = {tmp_path / "README.md": readme, tmp_path / "physics.md": doc}
    for path, text in pages.items():
        path.write_text(text)
    code = main(["--write", "--readme", str(tmp_path / "README.md"), "--physics-doc", str(tmp_path / "physics.md")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert {p: p.read_text() for p in pages} == pages


@pytest.mark.parametrize("where", ["missing.md", "."])
def test_findings_write_at_a_missing_or_folder_readme_is_one_line(tmp_path, capsys, where):
    from analysis.findings import main

    assert main(["--write", "--readme", str(tmp_path / where)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("module", ["analysis.sensitivity", "analysis.cartpole_gap"])
def test_a_report_section_run_as_a_module_says_where_it_runs(module, monkeypatch, capsys):
    """python -m analysis.sensitivity --help printed nothing, rc 0, though the map listed it as an
    entry point: --help now shows what it is, and a bare run points to analysis.reproduce (exit 2)."""
    import runpy

    for argv, code in (([module, "--help"], 0), ([module], 2)):
        monkeypatch.delitem(sys.modules, module, raising=False)  # run fresh, as python -m does (no runpy warning)
        monkeypatch.setattr(sys, "argv", argv)
        with pytest.raises(SystemExit) as e:
            runpy.run_module(module, run_name="__main__")
        out = capsys.readouterr()
        assert e.value.code == code
        if code == 0:
            assert out.out.startswith(f"usage: python -m {module}") and "analysis.reproduce" in out.out
        else:
            assert len(out.err.strip().splitlines()) == 1 and "run python -m analysis.reproduce" in out.err


# --- physics_delta reads only a true pair of the plan's runs ----------------------------------------


def _delta_folder(tmp_path, name, journal: bytes | None) -> Path:
    folder = tmp_path / name
    folder.mkdir()
    (folder / "plan.sha256").write_text(planmod.load().sha256 + "\n")
    if journal is not None:
        (folder / "runs.jsonl.gz").write_bytes(journal)
    return folder


def _journal(physics: str) -> bytes:
    import gzip

    cell = ["mountaincar", "q", physics, [["preset", planmod.load().doc["preset"]]]]
    row = {"cell": cell, "run": 0, "row": {"seed": planmod.load().seed, "LE": 100.0}}
    return gzip.compress((json.dumps(row) + "\n").encode())


@pytest.mark.parametrize(
    "case, message",
    [
        ("same", "are one folder"),
        ("swapped", "holds no equations runs (mujoco-native): are the folders swapped?"),
        ("missing", "holds no equations runs (no run at all)"),
        ("cut", "is not a whole gzip journal"),
        ("few", "no runs of t4-bq-q-LE in both folders"),
        ("out-is-a-file", "File exists"),
    ],
)
def test_physics_delta_refuses_what_is_not_a_pair_of_the_plans_runs(tmp_path, capsys, case, message):
    """The same folder twice, swapped folders, a missing or cut journal, runs of other cells (a
    --quick mismatch) each wrote an all-inconclusive table of 0 runs with rc 0, or a traceback;
    --out at a file, a traceback. Now one line, exit 2, and no table."""
    from analysis.physics_delta import main

    eq = {"missing": None, "cut": b"\x1f\x8b\x08\x00 cut", "swapped": _journal("mujoco-native")}.get(
        case, _journal("equations")
    )
    eq_dir = _delta_folder(tmp_path, "eq", eq)
    mj_dir = eq_dir if case == "same" else _delta_folder(tmp_path, "mj", _journal("mujoco-native"))
    out = tmp_path / "table"
    if case == "out-is-a-file":
        out.write_text("a file\n")
        import shutil  # a pair with a whole table: the committed runs

        shutil.copy(ROOT / "analysis/report/runs.jsonl.gz", eq_dir / "runs.jsonl.gz")
        shutil.copy(ROOT / "analysis/report/mujoco-native/runs.jsonl.gz", mj_dir / "runs.jsonl.gz")
    code = main([str(eq_dir), str(mj_dir), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (out.is_dir() and any(out.iterdir()))


@pytest.mark.parametrize(
    "module, args, message",
    [
        ("analysis.robustness", ["--design", "--quick"], "--design and --quick are two modes"),
        ("analysis.robustness", ["--quick", "--ray-address", "127.0.0.1:1"], "--ray-address goes with --executor ray"),
        ("analysis.confirm", ["--quick", "--ray-address", "127.0.0.1:1"], "--ray-address goes with --executor ray"),
        ("analysis.bench", ["--vector", "--mujoco"], "--vector and --mujoco are two modes"),
    ],
)
def test_options_that_cannot_go_together_are_refused_before_anything_runs(tmp_path, capsys, module, args, message):
    """They were taken silently: --design won over --quick, one bench mode ran, --ray-address was
    ignored on local processes."""
    import importlib

    main = importlib.import_module(module if module != "analysis.bench" else "analysis.bench.__main__").main
    out = [] if module == "analysis.bench" else ["--out", str(tmp_path / "out")]
    assert main(args + out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["robustness", "confirm", "survival", "reproduce"])
def test_a_failed_run_stops_a_campaign_in_one_line_and_resume_finishes_it(tmp_path, capsys, monkeypatch, tool):
    """A run that fails (on Ray: twice, its node lost both times) ends the part "stopped", exit 1,
    one line naming the run and --resume; the journal keeps the runs before it, and --resume
    finishes the campaign. Before, a traceback, and the part stayed "running (cut)"."""
    import importlib

    from bqlmj import executor

    main, real, calls = importlib.import_module(f"analysis.{tool}").main, executor.run_one, []

    def flaky(*job):
        calls.append(job)
        if len(calls) == 3:
            raise RuntimeError("q run 2 (seed 7) failed twice on Ray: the node it ran on died")
        return real(*job)

    monkeypatch.setattr(executor, "run_one", flaky)
    out, argv = tmp_path / "out", ["--quick", "--out", str(tmp_path / "out"), "--workers", "1"]
    assert main(argv) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith(f"analysis.{tool}")]
    assert len(err) == 1 and "stopped: q run 2 (seed 7) failed twice on Ray" in err[0] and "--resume" in err[0], err
    assert "2 finished runs are in" in err[0]
    if tool != "reproduce":  # the campaigns keep their parts on record
        parts = json.loads((out / "session.json").read_text())["parts"]
        assert [(p["ended"], p["runs_made"]) for p in parts] == [("stopped: a run failed", 2)]
    monkeypatch.setattr(executor, "run_one", real)
    assert main([*argv, "--resume"]) == 0
    if tool != "reproduce":
        parts = json.loads((out / "session.json").read_text())["parts"]
        assert [p["ended"] for p in parts] == ["stopped: a run failed", "finished"] and parts[1]["resumed"] == 2


def test_a_failed_run_stops_calibrate_in_one_line_with_nothing_written(tmp_path, capsys, monkeypatch):
    """calibrate keeps no journal: a failed run is one line, exit 1, and no report or preset
    (before, a traceback)."""
    from analysis import calibrate
    from bqlmj import executor

    def failing(*job):
        raise RuntimeError("q run 0 (seed 7) failed twice on Ray: the node it ran on died")

    monkeypatch.setattr(executor, "run_one", failing)
    out, presets = tmp_path / "out", tmp_path / "presets"
    assert calibrate.main(["--quick", "--out", str(out), "--presets", str(presets), "--workers", "1"]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("analysis.calibrate")]
    assert err == [
        "analysis.calibrate: stopped: q run 0 (seed 7) failed twice on Ray: the node it ran on died; nothing written"
    ]
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


@pytest.mark.parametrize(
    "tool, folder", [("confirm", "analysis"), ("robustness", "analysis/archive/plan-v3"), ("survival", "analysis")]
)
def test_a_deciding_session_under_a_plan_not_committed_as_it_is_is_refused(tmp_path, capsys, tool, folder):
    """The three campaigns share one refusal (campaign.refused_unfrozen): a copy of the committed plan
    (and of the base plan it names) outside git is not frozen; one line, exit 2, --out untouched."""
    import importlib

    own = "plan.toml" if tool == "confirm" else f"{tool}.toml"
    (tmp_path / "p.toml").write_bytes((ROOT / folder / own).read_bytes())
    (tmp_path / "plan.toml").write_bytes((ROOT / folder / "plan.toml").read_bytes())
    main = importlib.import_module(f"analysis.{tool}").main
    assert main(["--plan", str(tmp_path / "p.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"analysis.{tool}: error: {tmp_path / 'p.toml'} is not committed as it is: freeze it in a commit first "
        "(or --allow-unfrozen)"
    ]
    assert not (tmp_path / "out").exists()


def test_a_figure_cut_while_it_is_written_leaves_the_earlier_one(tmp_path, monkeypatch):
    """The variant study's figure was written by savefig(path) in place: a kill or a full disk in the
    middle left a cut PNG where the last good one had been. It is now written beside and renamed."""
    from matplotlib.figure import Figure

    from analysis.robustness.report import figure

    path = tmp_path / "robustness.png"
    path.write_bytes(b"the earlier figure")

    def cut(self, target, **kw):
        if isinstance(target, (str, Path)):
            target = open(target, "wb")
        target.write(b"\x89PNG half")
        target.flush()
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", cut)
    row = {"id": "c", "variant": "rk4", "e_base": 0.5, "e_changed": 0.4, "base_ci": (0.3, 0.7)}
    with pytest.raises(OSError):
        figure([{**row, "changed_ci": (0.2, 0.6), "verdict": "unchanged"}], path)
    assert path.read_bytes() == b"the earlier figure" and [p.name for p in tmp_path.iterdir()] == [path.name]
