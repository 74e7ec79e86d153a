"""Input files and options a user can get wrong: each refused in one line that names the
mistake (and the nearest valid name), exit status 2, nothing written."""

import json
import os
import subprocess
import sys

import pytest

from bqlmj import tasks
from bqlmj.config import load_preset
from tests import ROOT
from tests.cli import start, train


@pytest.mark.parametrize(
    "doc, message",
    [
        ({"name": "x", "tasks": {"cliff-walk": {"all": {}}}}, "unknown task 'cliff-walk' (did you mean 'cliffwalk'?)"),
        ({"name": "x", "Tasks": {}}, "unknown key 'Tasks' (did you mean 'tasks'?)"),
        (
            {"name": "x", "tasks": {"cliffwalk": {"methods": {"q": {"al": 0.5}}}}},
            "unknown field 'al' (did you mean 'alpha'?)",
        ),
        ({"name": "x", "tasks": {"cliffwalk": {"methods": {"bq-q": {"t0": 1.0}}}}}, "unknown method 'bq-q'"),
        ({"name": "x", "tasks": {"cartpole": {"every": {}}}}, "unknown key 'every'"),
        ({"preset": "paper-calibrated", "config": {}}, "unknown key 'preset'"),  # a summary.json passed as a preset
    ],
)
def test_a_preset_with_an_unknown_key_names_it(tmp_path, doc, message):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        load_preset(str(path))


def test_a_deeply_nested_preset_is_an_error_not_a_traceback(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="nested too deeply"):
        load_preset(str(path))


def test_train_refuses_a_misspelt_preset_in_one_line(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"name": "x", "tasks": {"cliffwalk": {"methods": {"q": {"t_0": 1.0}}}}}))
    p = train("cliffwalk", "--preset", str(path), "--no-record", "--out", str(tmp_path / "out"), timeout=300, cwd=ROOT)
    assert p.returncode == 2 and "unknown field 't_0' (did you mean 't0'?)" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_the_shipped_presets_pass_the_schema():
    for name in ("paper-calibrated", "literal"):
        assert load_preset(name)["tasks"]


@pytest.mark.slow  # over 3 s (issue 34: the fast tier under 2 min)
@pytest.mark.parametrize(
    "args, message",
    [(["--seed", "-1"], "--seed must be in 0..2**63-1"), (["--workers", "0"], "--workers must be >= 1")],
)
def test_reproduce_refuses_bad_options_in_one_line(tmp_path, args, message):
    p = subprocess.run(
        [sys.executable, "-m", "analysis.reproduce", "--quick", "--out", str(tmp_path / "o"), *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert p.returncode == 2 and message in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_a_tiny_runs_fraction_still_gives_every_cell_three_runs():
    from analysis.store import Context

    ctx = Context(runs_fraction=0.02)
    assert [ctx.runs(t) for t in ("cliffwalk", "mountaincar", "cartpole")] == [3, 3, 3]


def test_the_console_script_front_door():
    from bqlmj import __version__
    from bqlmj.cli import main

    p = subprocess.run([sys.executable, "-m", "bqlmj.cli", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout.strip() == f"bqlmj {__version__}"
    assert main(["nope"]) == 2 and main([]) == 2


def test_train_through_the_console_script(tmp_path):
    from bqlmj.cli import main

    assert (
        main(["train", "cliffwalk", "--method", "q", "--runs", "2", "--no-record", "--out", str(tmp_path / "o")]) == 0
    )
    assert (tmp_path / "o" / "summary.json").exists()


def test_gymnasiums_low_high_reset_options():
    import gymnasium as gym
    import numpy as np

    import bqlmj  # noqa: F401

    cart = gym.make("bqlmj/CartPole-v0")
    s = cart.reset(seed=0, options={"low": -0.01, "high": 0.01})[0]
    assert np.all(np.abs(s) <= 0.01) and np.all(s != 0)  # every entry drawn, as CartPole-v1
    car = gym.make("bqlmj/MountainCar-v0")
    x, v = car.reset(seed=0, options={"low": -0.6, "high": -0.4})[0]
    assert -0.6 <= x <= -0.4 and v == 0.0  # the position, at rest, as MountainCar-v0
    with pytest.raises(ValueError, match="low <= high"):
        car.reset(options={"low": 0.2, "high": -0.4})
    with pytest.raises(ValueError, match="outside"):
        car.reset(options={"low": -3.0, "high": -2.0})


def test_the_vector_env_takes_a_start_state():
    import gymnasium as gym
    import numpy as np

    import bqlmj  # noqa: F401

    v = gym.make_vec("bqlmj/CartPole-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert np.array_equal(v.reset(options={"state": [0.1, 0, 0.02, 0]})[0], np.tile([0.1, 0, 0.02, 0], (3, 1)))
    rows = [[0.1, 0, 0.02, 0], [0, 0, 0, 0], [0.2, 0, 0, 0]]
    assert np.array_equal(v.reset(options={"state": rows})[0], np.array(rows))
    with pytest.raises(ValueError, match="unknown reset option"):
        v.reset(options={"low": 0.0})
    with pytest.raises(ValueError, match="one state or 3"):
        v.reset(options={"state": rows[:2]})


def _train_sh(tmp_path, redirect):
    cmd = f"{sys.executable} -m bqlmj.train cliffwalk --method q --runs 2 --no-record --out {tmp_path / 'o'} {redirect}"
    return subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=300, cwd=ROOT)


def test_train_to_a_full_stdout_says_so_in_one_line(tmp_path):
    p = _train_sh(tmp_path, "> /dev/full")
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("bqlmj.train: the summary could not be written to stdout")
    assert (tmp_path / "o" / "summary.json").exists()


@pytest.mark.slow
def test_train_into_a_closed_reader_or_with_stderr_closed(tmp_path):
    p = _train_sh(tmp_path, "2>/dev/null | head -c 1; exit ${PIPESTATUS[0]}")
    assert p.returncode == 0 and (tmp_path / "o" / "summary.json").exists()
    (tmp_path / "o").rename(tmp_path / "first")
    p = _train_sh(tmp_path, "2>&-")
    assert p.returncode == 0 and "results:" in p.stdout and (tmp_path / "o" / "summary.json").exists()


@pytest.mark.slow
def test_connect_with_no_viewer_listening_ends_and_keeps_the_file(tmp_path):
    import time

    t0 = time.time()
    p = train(
        "cliffwalk",
        "--method",
        "q",
        "--runs",
        "1",
        "--connect",
        "rerun+http://127.0.0.1:9/proxy",
        "--out",
        str(tmp_path / "o"),
        timeout=240,
        cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr[-1000:]
    assert time.time() - t0 < 200
    files = sorted(f.name for f in (tmp_path / "o").iterdir())
    assert files == ["curves.csv", "episodes.rrd", "runs.csv", "summary.json"]  # no .episodes.rrd.tmp<pid> left


def test_help_shows_the_values_of_the_methods_and_preset_named():
    from bqlmj.config import default_config

    def help_of(*args):
        return train("cartpole", *args, "--help", timeout=120, cwd=ROOT).stdout

    def t0_line(text):
        return " ".join(text.split("\n  --t0 T0", 1)[1].split("--t-decay", 1)[0].split())

    for args, method, preset in (
        (("--method", "q"), "q", "paper-calibrated"),
        (("--method", "q", "--preset", "uncalibrated"), "q", "uncalibrated"),
    ):
        want = default_config("cartpole", method, preset=preset).t0
        assert f"(default: {want!r})" in t0_line(help_of(*args)), args
    text = help_of()
    for block in text.split("\n  --")[1:]:
        assert " ".join(block.split()).count("(default:") <= 1, block


@pytest.mark.slow
def test_a_results_folder_loads_as_a_frame_with_empty_cells_for_missing_metrics(tmp_path):
    import math

    from bqlmj import results

    out = tmp_path / "o"
    p = train(
        "mountaincar",
        "--method",
        "q",
        "--runs",
        "2",
        "--episodes",
        "3",
        "--test-episodes",
        "2",
        "--test-max-steps",
        "5",
        "--no-record",
        "--out",
        str(out),
        timeout=300,
        cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr[-1000:]
    lines = (out / "runs.csv").read_text().splitlines()
    assert "nan" not in ",".join(lines) and lines[1].split(",")[lines[0].split(",").index("TLE")] == ""
    frame = results.load(out)
    assert list(frame.columns[:1]) == ["task"] and {"physics", "preset", "variant"} <= set(frame.columns)
    assert (frame["task"] == "mountaincar").all() and len(frame) == 2 and math.isnan(frame["TLE"].iloc[0])


def test_a_deleted_working_folder_is_one_line(tmp_path):
    script = (
        f"mkdir {tmp_path}/gone && cd {tmp_path}/gone && rmdir {tmp_path}/gone && exec {sys.executable} -m "
        f"bqlmj.train cliffwalk --method q --runs 4 --workers 2 --no-record --out {tmp_path}/r"
    )
    p = subprocess.run(["sh", "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and p.stderr.strip() == (
        "bqlmj.train: error: the working folder no longer exists; cd into one that does"
    ), p.stderr[-1500:]


@pytest.mark.parametrize("tool", ["reproduce", "confirm"])
def test_analysis_without_its_extra_says_what_to_install(tmp_path, tool):
    (tmp_path / "scipy").mkdir()  # a scipy that is not there
    (tmp_path / "scipy" / "__init__.py").write_text("raise ImportError(\"No module named 'scipy'\", name='scipy')\n")
    root = ROOT
    p = subprocess.run(
        [sys.executable, "-m", f"analysis.{tool}", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=root,
        env=dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{root}"),
    )
    assert p.returncode == 2 and p.stderr.strip() == (
        "python -m analysis: error: analysis needs the analysis extra (scipy is missing): pip install -e '.[analysis]'"
    ), p.stderr


@pytest.mark.slow
def test_two_sweeps_started_in_the_same_second_get_a_default_folder_each(tmp_path):
    procs = [start("cliffwalk", "--method", "q", "--runs", "2", "--no-record", cwd=tmp_path) for _ in range(3)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0, 0], [p.stderr.read()[-500:] for p in procs]
    folders = sorted((tmp_path / "runs").iterdir())
    assert len(folders) == 3 and all((f / "runs.csv").is_file() for f in folders)


def test_a_large_model_says_it_is_loading(tmp_path, capsys):
    from bqlmj.mujoco_backend import BIG_MODEL, load_model, model_path

    big = tmp_path / "cartpole.xml"
    big.write_text(model_path("cartpole.xml").read_text() + "<!--" + "x" * (BIG_MODEL + 1) + "-->\n")
    load_model(tasks.get("cartpole"), big)
    err = capsys.readouterr().err
    assert f"bqlmj: loading MJCF model {big} (20 MB): MuJoCo compiles it" in err
    load_model(tasks.get("cartpole"))
    assert capsys.readouterr().err == ""  # the shipped model says nothing


def test_results_load_reads_a_folder_by_the_rules_resume_reads_it(tmp_path):
    """bqlmj.results.load returned a cut last line as data, and an empty frame for an empty or
    headless runs.csv; it now refuses each as --resume does, naming itself, not --resume."""

    from bqlmj.results import BadResults, load

    out = tmp_path / "run"
    p = train(
        "cliffwalk", "--method", "q", "--runs", "2", "--episodes", "5", "--no-record", "--out", str(out), timeout=300
    )
    assert p.returncode == 0, p.stderr[-500:]
    frame = load(out)
    assert len(frame) == 2 and list(frame["task"]) == ["cliffwalk"] * 2 and list(frame["run"]) == [0, 1]
    text = (out / "runs.csv").read_text()
    (out / "runs.csv").write_text(text[:-7])  # the last line cut
    with pytest.raises(BadResults, match=r"bqlmj.results.load\(.*the last line is cut off"):
        load(out)
    for broken in ("", text.split("\n")[0][:20]):  # empty, and a header cut short
        (out / "runs.csv").write_text(broken)
        with pytest.raises(BadResults, match=r"bqlmj.results.load\("):
            load(out)
    (out / "summary.json").unlink()
    with pytest.raises(BadResults, match=r"bqlmj.results.load\(.*: no summary.json there$"):
        load(out)


@pytest.mark.parametrize(
    "args,message",
    [
        (["cliffwalk", "--integrator", "explicit"], "integrator is a setting of the cart-pole balancing"),
        (["mountaincar", "--integrator", "explicit"], "integrator is a setting of the cart-pole balancing"),
        (["cartpole", "--test-starts", "rest"], "test_starts is a setting of the mountain car"),
        (["cartpole", "--learn-starts", "per-run"], "learn_starts is a setting of the cliff walking"),
        (["cartpole", "--test-episodes", "3"], "test_episodes is a setting of the mountain car"),
        (["cliffwalk", "--test-episodes", "40"], "test_episodes is a setting of the mountain car"),
        (["cartpole", "--test-max-steps", "40"], "test_max_steps is a setting of the cliff walking"),
    ],
)
def test_a_setting_of_another_task_is_refused_even_at_its_default(tmp_path, args, message, capsys):
    from bqlmj.train import main

    assert main([*args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args,message",
    [
        (["--method", "q", "--th-p", "2"], "th_p is a setting of adaptive-q, bq-adaptive-q; --method runs q"),
        (["--method", "q", "sa-q", "--alpha-b", "0.1"], "alpha_b is a setting of bq-q, bq-sarsa"),
        (["--method", "sarsa", "--t-low", "0.3"], "t_low is a setting of eql, esl, bq-eql, bq-esl"),
    ],
)
def test_a_methods_setting_that_no_method_run_reads_is_refused(tmp_path, args, message, capsys):
    """Stored silently before (the configuration kept a value nothing read)."""
    from bqlmj.train import main

    assert main(["cartpole", *args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_a_methods_setting_is_taken_when_one_method_run_reads_it():
    from bqlmj.train import build_parser, resolve

    args = build_parser("cartpole").parse_args(["cartpole", "--method", "q", "adaptive-q", "--th-p", "2"])
    assert [c.th_p for c in resolve(args)] == [2.0, 2.0]


@pytest.mark.parametrize(
    "task,listed,unlisted",
    [
        (
            "cartpole",
            ("--integrator", "--angle-unit"),
            ("--test-episodes", "--test-max-steps", "--starts", "--learn-starts"),
        ),
        ("cliffwalk", ("--test-max-steps", "--learn-starts"), ("--test-episodes", "--integrator", "--test-starts")),
        ("mountaincar", ("--test-episodes", "--test-max-steps", "--starts"), ("--integrator", "--learn-starts")),
    ],
)
def test_a_tasks_help_lists_its_own_settings_and_no_other_tasks(task, listed, unlisted):
    from bqlmj.train import build_parser

    text = build_parser(task).format_help()
    assert all(f"{o} " in text for o in listed) and not any(f"{o} " in text for o in unlisted)


@pytest.mark.parametrize(
    "doc,message",
    [
        ({"name": "x"}, 'a preset must have a "tasks" object'),
        ({"tasks": {"cliffwalk": {"all": {"integrator": "explicit"}}}}, "tasks.cliffwalk.all: integrator is a setting"),
        (
            {"tasks": {"cartpole": {"methods": {"q": {"starts": "full"}}}}},
            "tasks.cartpole.methods.q: starts is a setting",
        ),
    ],
)
def test_a_preset_refuses_what_the_command_line_refuses(tmp_path, doc, message):
    import json

    from bqlmj.config import load_preset

    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        load_preset(str(path))


def test_a_model_that_includes_a_file_outside_its_folder_is_hashed_not_refused(tmp_path):
    """MuJoCo reads <include file="/abs/x.xml"> (and "../x.xml") as well; summary.json's model hash
    failed on the absolute one with pathlib's raw 'is not in the subpath of' error."""
    import hashlib

    from bqlmj import tasks
    from bqlmj.mujoco_backend import model_digest
    from bqlmj.physics import model_path

    text = model_path("cartpole.xml").read_text()
    opt = text[text.index("  <option") : text.index("  </option>") + len("  </option>\n")]
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "option.xml").write_text(f"<mujoco>\n{opt}</mujoco>\n")
    (tmp_path / "model").mkdir()
    main = tmp_path / "model" / "main.xml"
    for include in ("../shared/option.xml", str(tmp_path / "shared" / "option.xml")):
        main.write_text(text.replace(opt, f'  <include file="{include}"/>\n'))
        digest = model_digest(tasks.get("cartpole"), main)
        assert set(digest["files"]) == {"main.xml", "../shared/option.xml"}
        assert (
            digest["files"]["../shared/option.xml"]
            == hashlib.sha256(opt.join(("<mujoco>\n", "</mujoco>\n")).encode()).hexdigest()
        )
