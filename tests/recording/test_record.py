"""Rerun recordings read back with Rerun's own reader."""

import collections
import csv
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

import bqlmj  # noqa: F401
from bqlmj import tasks
from bqlmj.record import check_recording
from bqlmj.tasks.cartpole import FORCES
from tests import ROOT
from tests.cli import start, train, train_ok


def train_in(out, *args):
    return train_ok(*args, "--runs", "2", "--workers", "1", "--out", str(out))


def read(path):
    """entity path -> {column: values ordered by step}."""
    reader = RrdReader(str(path))
    data = collections.defaultdict(lambda: collections.defaultdict(list))
    for ch in reader.stream(store=reader.recordings()[0]):
        rb = ch.to_record_batch()
        if any(f.name.startswith("Clear:") for f in rb.schema):  # an episode's end: where its lines break
            continue
        for field in rb.schema:
            if not pa.types.is_timestamp(field.type):  # log_time: not needed here
                data[ch.entity_path][field.name] += rb.column(field.name).to_pylist()
    out = {}
    for entity, cols in data.items():
        if "step" in cols:
            order = np.argsort(cols["step"], kind="stable")
            cols = {k: [v[i] for i in order] if len(v) == len(order) else v for k, v in cols.items()}
        out[entity] = cols
    return reader, out


def scalars(data, entity):
    return np.array([v[0] for v in data[entity]["Scalars:scalars"]])


def episode(data, entity, e):
    """The rows of ``entity`` that belong to recorded episode ``e`` (a phase's recorded
    episodes share its entities, told apart by the ``episode`` timeline)."""
    cols = data[entity]
    rows = [i for i, v in enumerate(cols["episode"]) if v == e]
    return {k: [v[i] for i in rows] for k, v in cols.items() if len(v) == len(cols["episode"])}


def ep_scalars(data, entity, e):
    return np.array([v[0] for v in episode(data, entity, e)["Scalars:scalars"]])


@pytest.fixture(scope="module")
def cartpole_rrd(tmp_path_factory):
    out = tmp_path_factory.mktemp("cp")
    train_in(
        out,
        "cartpole",
        "--method",
        "bq-q",
        "--episodes",
        "30",
        "--max-steps",
        "400",
        "--record-every",
        "10",
        "--physics",
        "mujoco",
    )
    return out


@pytest.mark.slow
def test_documented_entities_and_row_counts(cartpole_rrd):
    reader, data = read(cartpole_rrd / "episodes.rrd")
    rows = list(csv.DictReader(open(cartpole_rrd / "runs.csv")))
    trials = int(rows[0]["trials"])
    p = "/bq-q/run_0/learn"
    eps = sorted(set(data[f"{p}/state/x"]["episode"]))
    assert eps == sorted(set(range(0, trials, 10)) | {trials - 1})  # first, every 10th, the last (success or 30th)
    lengths = scalars(data, "/bq-q/run_0/metrics/learn/length").astype(int)
    assert len({e for e in data if e.startswith("/bq-q/")}) < 40  # one subtree per phase, not one per episode
    for ep in eps:
        steps = episode(data, f"{p}/state/x", ep)["step"]
        n, first = len(steps), int(lengths[:ep].sum())  # the phase's step count: episodes follow one another
        assert n >= 1 and steps == list(range(first, first + n))
        for leaf in (
            "state/x_dot",
            "state/theta",
            "state/theta_dot",
            "action",
            "reward",
            "temperature",
            "td_error",
            "index",
            "q/a0",
            "q/a4",
            "scene/cart",
            "scene/pole",
        ):
            assert len(episode(data, f"{p}/{leaf}", ep)["step"]) == n, leaf
        assert f"{p}/scene/world/rail" in data and f"{p}/scene/pole/pole" in data
    assert len(scalars(data, "/bq-q/run_0/metrics/learn/length")) == trials
    assert "/bq-q/run_0/q_table" in data and "/bq-q/run_0/policy" in data
    assert "/bq-q/run_1/learn/state/x" not in data  # only run 0 is recorded by default
    assert reader.blueprints()


def test_logged_states_are_the_environment_trajectory(cartpole_rrd):
    _, data = read(cartpole_rrd / "episodes.rrd")
    p = "/bq-q/run_0/learn"
    states = np.stack([ep_scalars(data, f"{p}/state/{v}", 10) for v in ("x", "x_dot", "theta", "theta_dot")], axis=1)
    forces = ep_scalars(data, f"{p}/action", 10)  # logged in N, the task's unit
    assert set(forces) <= set(FORCES)
    actions = [FORCES.index(f) for f in forces]
    rewards = ep_scalars(data, f"{p}/reward", 10)
    integrator = json.loads((cartpole_rrd / "summary.json").read_text())["config"]["bq-q"]["integrator"]
    env = gym.make("bqlmj/CartPole-v0", integrator=integrator)  # the run's reading of Eqs. (13)-(16)
    obs, _ = env.reset(options={"state": states[0]})
    for i, a in enumerate(actions):
        np.testing.assert_allclose(obs, states[i], rtol=1e-9, atol=1e-12)
        obs, r, term, _, _ = env.step(int(a))
        assert r == rewards[i]
    assert term  # a recorded failed trial ends in failure
    # The scene's cart follows x, and the pole's hinge angle is theta (MuJoCo's kinematics).
    cart = np.array(episode(data, f"{p}/scene/cart", 10)["Transform3D:translation"]).reshape(-1, 3)[:, 0]
    np.testing.assert_allclose(cart, states[:, 0], atol=1e-12)
    quat = np.array(episode(data, f"{p}/scene/pole", 10)["Transform3D:quaternion"]).reshape(-1, 4)  # x y z w
    np.testing.assert_allclose(2 * np.arctan2(quat[:, 1], quat[:, 3]), states[:, 2], atol=1e-9)


def test_rerun_verify_accepts_the_file(cartpole_rrd):
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    p = subprocess.run(
        [exe, "rrd", "verify", str(cartpole_rrd / "episodes.rrd")], capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr


@pytest.mark.slow
def test_cliff_and_mountaincar_recordings(tmp_path):
    train_in(tmp_path / "c", "cliffwalk", "--method", "sarsa", "--episodes", "20")
    _, data = read(tmp_path / "c" / "episodes.rrd")
    p = "/sarsa/run_0/learn"
    cells = ep_scalars(data, f"{p}/state/cell", 0)
    xy = np.array(episode(data, f"{p}/scene/agent", 0)["Points2D:positions"]).reshape(-1, 2)
    np.testing.assert_array_equal(xy[:, 0] + 12 * xy[:, 1], cells)
    assert f"{p}/scene/grid" in data and "/sarsa/run_0/policy" in data
    assert 0 in data["/sarsa/run_0/test/state/cell"]["episode"]
    # Figs. 6-11's drawing: the test episode from P traced and drawn over the policy's arrows
    from bqlmj.tasks.cliffwalk import BOTTOM_LEFT, START_CELLS

    featured = START_CELLS.index(BOTTOM_LEFT)
    from_p = ep_scalars(data, "/sarsa/run_0/test/state/cell", featured)
    assert from_p[0] == BOTTOM_LEFT
    (strip,) = data["/sarsa/run_0/policy/featured/path"]["LineStrips2D:strips"][0]
    cells = [x + 12 * y for x, y in strip]  # the cells before each step, then the one after the last
    np.testing.assert_array_equal(cells[:-1], from_p)
    if ep_scalars(data, "/sarsa/run_0/test/reward", featured)[-1] == 10.0:  # arrived: the path ends at G
        assert cells[-1] == 59
    train_in(
        tmp_path / "m",
        "mountaincar",
        "--method",
        "bq-q",
        "--episodes",
        "5",
        "--test-episodes",
        "2",
        "--physics",
        "equations",
    )
    _, data = read(tmp_path / "m" / "episodes.rrd")
    p = "/bq-q/run_0/learn"
    x = ep_scalars(data, f"{p}/state/x", 4)
    car = np.array(episode(data, f"{p}/scene/arm", 4)["Transform3D:quaternion"]).reshape(-1, 4)
    phi = 2 * np.arctan2(-car[:, 1], car[:, 3])  # hinge about -y
    np.testing.assert_allclose(np.unwrap(phi), 3 * x + math.pi / 2, atol=1e-9)
    for rrd in (tmp_path / "c" / "episodes.rrd", tmp_path / "m" / "episodes.rrd"):
        assert check_recording(rrd) == [], rrd  # every box, point and line drawn, every view with data


def test_the_cartpole_recording_draws_all_it_logs(cartpole_rrd):
    assert check_recording(cartpole_rrd / "episodes.rrd") == []


def test_check_recording_finds_what_a_viewer_would_drop(tmp_path):
    """The cliff walk's grid was logged with 60 centres and one size: Rerun's primary component of
    Boxes2D is the size, so the viewer drew one box. One colour for all (clamping) is no fault."""
    import rerun as rr
    import rerun.blueprint as rrb

    centers = np.c_[np.arange(60) % 12, np.arange(60) // 12]

    def recording(name, sizes, origin="grid"):
        rec = rr.RecordingStream("check", recording_id=name)
        rec.save(str(tmp_path / f"{name}.rrd"))
        rec.log("grid", rr.Boxes2D(centers=centers, sizes=sizes, colors=[(9, 9, 9)]), static=True)
        rec.send_blueprint(rrb.Blueprint(rrb.Spatial2DView(origin=origin)))
        rec.flush()
        rec.disconnect()
        return check_recording(tmp_path / f"{name}.rrd")

    assert recording("whole", [[0.95, 0.95]] * 60) == []
    (one,) = recording("one", [0.95, 0.95])
    assert one.startswith("/grid: Boxes2D row 0 draws 1 of") and "'centers': 60" in one
    assert recording("elsewhere", [[0.95, 0.95]] * 60, origin="nothing") == [
        "the blueprint's view of /nothing shows no data"
    ]


def test_no_record(tmp_path):
    train_in(tmp_path, "cliffwalk", "--method", "q", "--episodes", "10", "--no-record")
    assert not (tmp_path / "episodes.rrd").exists()


@pytest.mark.slow
def test_recording_interrupted_by_ctrl_c_is_a_valid_file(tmp_path):
    import signal
    import time

    out = tmp_path / "r"
    proc = start(
        "cliffwalk",
        "--method",
        "q",
        "sarsa",
        "--runs",
        "60",
        "--record-runs",
        "60",
        "--record-every",
        "5",
        "--workers",
        "1",
        "--out",
        str(out),
    )
    rrd = out / "episodes.rrd"
    t0 = time.time()

    def size():  # the recording, under its temporary name: the curves while the runs learn, then the episodes
        return sum(p.stat().st_size for p in out.glob(".episodes.rrd.tmp*"))

    def trained():
        return (out / "runs.csv").exists() and len((out / "runs.csv").read_text().splitlines()) == 121

    while not (out.exists() and trained()):
        assert proc.poll() is None and time.time() - t0 < 300, proc.stderr.read() if proc.poll() is not None else "slow"
        time.sleep(0.05)
    before = size()
    while size() < before + 200_000:  # the recording pass has logged a while
        assert proc.poll() is None and time.time() - t0 < 300, proc.stderr.read() if proc.poll() is not None else "slow"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130
    assert len(list(csv.DictReader(open(out / "runs.csv")))) == 120  # every run had finished before recording
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    assert subprocess.run([exe, "rrd", "verify", str(rrd)], capture_output=True, timeout=120).returncode == 0
    assert not list(out.glob(".*"))  # the finished part was renamed into place, nothing else left
    _, data = read(rrd)
    assert any(e.startswith("/q/run_0/learn/") for e in data)  # what was logged is readable


@pytest.mark.slow
def test_the_scene_is_the_runs_own_model(tmp_path):
    """--model-file is what the recorder draws, not the packaged model."""
    xml = (ROOT / "models" / "cartpole.xml").read_text()
    marked = xml.replace(
        '<geom name="cart" type="box"',
        '<geom name="marker" type="box" size="0.05 0.05 0.05" '
        'pos="0 0 0.2" rgba="1 0 0 1"/>\n      <geom name="cart" type="box"',
        1,
    )
    assert marked != xml
    (tmp_path / "marked.xml").write_text(marked)
    train_in(
        tmp_path / "r",
        "cartpole",
        "--method",
        "q",
        "--episodes",
        "3",
        "--max-steps",
        "50",
        "--physics",
        "mujoco",
        "--model-file",
        str(tmp_path / "marked.xml"),
    )
    _, data = read(tmp_path / "r" / "episodes.rrd")
    assert "/q/run_0/learn/scene/cart/marker" in data


@pytest.mark.slow
def test_a_physics_variant_is_drawn_as_its_own_model(tmp_path):
    """A longer pole is drawn longer: the recorder poses the model the run stepped on."""
    lengths = {}
    for variant in ("", "pole-length-1.2"):
        out = tmp_path / (variant or "base")
        train_in(
            out,
            "cartpole",
            "--method",
            "q",
            "--episodes",
            "3",
            "--max-steps",
            "50",
            "--physics",
            "mujoco-native",
            *(["--variant", variant] if variant else []),
        )
        _, data = read(out / "episodes.rrd")
        lengths[variant] = data["/q/run_0/learn/scene/pole/pole"]["Capsules3D:lengths"]
    assert np.ravel(lengths[""])[0] == pytest.approx(1.0) and np.ravel(lengths["pole-length-1.2"])[0] == pytest.approx(
        1.2
    )


@pytest.mark.slow
def test_the_degrees_reading_is_posed_in_radians(tmp_path):
    train_in(
        tmp_path,
        "cartpole",
        "--method",
        "q",
        "--episodes",
        "3",
        "--max-steps",
        "200",
        "--physics",
        "equations",
        "--angle-unit",
        "deg",
        "--integrator",
        "explicit",
    )
    _, data = read(tmp_path / "episodes.rrd")
    p = "/q/run_0/learn"
    theta_deg = ep_scalars(data, f"{p}/state/theta", 0)
    quat = np.array(episode(data, f"{p}/scene/pole", 0)["Transform3D:quaternion"]).reshape(-1, 4)
    assert np.abs(theta_deg).max() > 1.0  # a swing of degrees, where radians and degrees differ
    np.testing.assert_allclose(2 * np.arctan2(quat[:, 1], quat[:, 3]), np.radians(theta_deg), atol=1e-9)


def blueprint_items(path):
    """(kind, display name, origin) of every container and view of the file's blueprint(s)."""
    reader = RrdReader(str(path))
    items = []
    for store in reader.blueprints():
        for ch in reader.stream(store=store):
            rb = ch.to_record_batch()
            cols = {f.name: rb.column(f.name).to_pylist() for f in rb.schema if "Blueprint:" in f.name}
            for kind in ("ContainerBlueprint", "ViewBlueprint"):
                for i, name in enumerate(cols.get(f"{kind}:display_name", [])):
                    origin = cols.get(f"{kind}:space_origin", [None] * (i + 1))[i]
                    items.append((kind, name[0] if name else None, origin[0] if origin else None))
    return items


@pytest.mark.slow
def test_one_blueprint_with_a_labelled_tab_per_method(tmp_path):
    p = train_in(tmp_path, "cliffwalk", "--method", "sarsa", "bq-sarsa", "--episodes", "20")
    assert "recording: 100%" in p.stderr and "2/2" in p.stderr  # the recording pass has its own progress bar
    items = blueprint_items(tmp_path / "episodes.rrd")
    containers = sorted(n for k, n, _ in items if k == "ContainerBlueprint")
    expected = sorted(
        f"{m} {tab}"
        for m in ("sarsa", "bq-sarsa")
        for tab in ("learn episodes (step timeline)", "test episodes (step timeline)", "run_0")
    ) + ["bq-sarsa", "learning curves", "mean and band", "sarsa"]
    assert containers == sorted(expected)  # one blueprint: every tab once, each named by its method
    views = [(n, o) for k, n, o in items if k == "ViewBlueprint"]
    curves = [(n, o) for n, o in views if n.endswith("every run")]
    assert sorted(o.lstrip("/") for _, o in curves) == ["curves/bq-sarsa", "curves/sarsa"]
    assert all(o.lstrip("/") == f"curves/{n.split(':')[0]}" for n, o in curves)
    means = [(n, o) for n, o in views if n.endswith("mean and 25-75%")]
    assert means == [("sarsa and bq-sarsa: steps per episode, mean and 25-75%", "curves/mean/sarsa")]  # one plot
    assert views and all(
        o.lstrip("/").startswith(f"{n.split()[0]}/run_0") for n, o in views if (n, o) not in curves + means
    )  # no method shows another's data


def test_curve_band_by_hand():
    from bqlmj.results import curve_band

    episode, mean, lo, hi = curve_band([[1, 2, 3], [3, 4], [5]])
    np.testing.assert_array_equal(episode, [0, 1, 2])
    np.testing.assert_allclose(mean, [3, 3, 3])
    np.testing.assert_allclose(lo, [2, 2.5, 3])  # numpy's linear percentile: [1, 3, 5] -> 2, [2, 4] -> 2.5
    np.testing.assert_allclose(hi, [4, 3.5, 3])
    episode, mean, _, _ = curve_band([[1, 2, 3], [3, 4], [5]], least=2)  # only while 2 runs still learn
    np.testing.assert_array_equal(episode, [0, 1])
    episode, _, _, _ = curve_band([[1] * 20] + [[1] * 5] * 19)  # 1 of 20 learning: under a tenth
    np.testing.assert_array_equal(episode, range(5))


def test_mean_checkpoints():
    from bqlmj.sweep import mean_due

    assert [n for n in range(1, 101) if mean_due(n, 100)] == [1, 2, 4, 8, 10, 16, 20, 30, 32, 40, 50, 60, 64, 70,
                                                              80, 90, 100]  # fmt: skip
    assert [n for n in range(1, 4) if mean_due(n, 3)] == [1, 2, 3]


@pytest.mark.slow
def test_the_live_mean_is_the_finished_runs_band(tmp_path):
    """Per method, the mean and 25-75% band of its finished runs, logged at each checkpoint as an
    entity of its own: the last one over every run equals curve_band of curves.csv, and every
    earlier one is hidden, so one mean per method is drawn."""
    from bqlmj.results import curve_band, load_curves
    from bqlmj.sweep import mean_due

    p = train(
        "cliffwalk",
        "--method",
        "q",
        "bq-q",
        "--episodes",
        "20",
        "--runs",
        "6",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
    )
    assert p.returncode == 0, p.stderr
    _, data = read(tmp_path / "episodes.rrd")
    frame = load_curves(tmp_path)
    first = {e: data[e]["rerun.controls.RowId"][0] for e in data if e.startswith("/curves/mean/")}  # time-ordered
    assert first["/curves/mean/q/bq-q/v000"] < first["/curves/mean/q/q/v001"]  # run 0 of each before any run 1
    for m in ("q", "bq-q"):
        versions = sorted(e for e in data if e.startswith(f"/curves/mean/q/{m}/v"))
        assert len(versions) == sum(mean_due(n, 6) for n in range(1, 7)) == 6  # every run of 6
        for e in versions[:-1]:
            assert data[e]["SeriesLines:visible_series"] == [[False, False, False]]
        last = data[versions[-1]]
        assert last["SeriesLines:names"][0][0] == f"{m}: mean of 6 runs" and "SeriesLines:visible_series" not in last
        curves = [g["steps"].to_numpy() for _, g in frame[frame["method"] == m].groupby("run")]
        episode, mean, lo, hi = curve_band(curves)
        np.testing.assert_array_equal(last["episode"], episode)
        np.testing.assert_allclose(np.array(last["Scalars:scalars"]), np.c_[mean, lo, hi], rtol=0, atol=0)


def wait_listening(port, proc, seconds=60):
    import socket
    import time

    t0 = time.time()
    while time.time() - t0 < seconds:
        assert proc.poll() is None, "the server exited"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"nothing listens on {port}")


def rerun_exe():
    """The viewer's own binary: the ``rerun`` script is a Python wrapper that does not pass a
    SIGINT or SIGTERM on to it, so a viewer stopped through the wrapper could be left running
    without writing its --save file."""
    import rerun_cli

    binary = Path(rerun_cli.__file__).with_name("rerun")
    return str(binary) if binary.is_file() else shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


MESSAGE_HEADER = 16  # bytes before each message's payload in an .rrd stream


def received(path):
    """The entity paths of a viewer's --save file. A viewer stopped while it saves can leave
    its last message cut at its write buffer's edge (the file a multiple of 8 KiB): that one
    message is dropped and the whole ones before it are read."""
    import re
    import warnings

    path, trimmed = Path(path), False
    while True:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a saved stream has no footer
                reader = RrdReader(str(path))
                return {ch.entity_path for s in reader.recordings() for ch in reader.stream(store=s)}
        except RuntimeError as e:
            cut = re.search(r"Message payload \(start (\d+), length \d+\) exceeds file size", str(e))
            if cut is None or trimmed:
                raise
            whole = path.with_name(path.stem + "-whole.rrd")
            whole.write_bytes(path.read_bytes()[: int(cut.group(1)) - MESSAGE_HEADER])
            path, trimmed = whole, True


def test_a_save_file_cut_in_its_last_message_is_read_up_to_it(tmp_path):
    import warnings

    import rerun as rr

    rec = rr.RecordingStream("cut", recording_id="cut")
    rec.save(str(tmp_path / "whole.rrd"))
    for i in range(3):  # random points: 40 kB a message, which compression cannot shrink
        rec.log(f"e{i}", rr.Points2D(np.random.default_rng(i).random((5000, 2), dtype=np.float32)))
    rec.flush()
    rec.disconnect()
    data = (tmp_path / "whole.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(data[: len(data) - 20_000])  # inside the last points' payload
    with pytest.raises(RuntimeError, match="exceeds file size"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no footer
        reader = RrdReader(str(tmp_path / "cut.rrd"))
        [ch for s in reader.recordings() for ch in reader.stream(store=s)]
    got, everything = received(tmp_path / "cut.rrd"), received(tmp_path / "whole.rrd")
    assert got < everything and len(got & {"/e0", "/e1", "/e2"}) == 2  # all but the cut message's entity


@pytest.mark.slow
def test_connect_streams_to_a_running_viewer(tmp_path, free_port):
    import signal

    port = free_port()
    server = subprocess.Popen(
        [rerun_exe(), "--port", str(port), "--save", str(tmp_path / "got.rrd")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        # A shell that starts the suite in the background makes it ignore SIGINT, and the viewer
        # would inherit that and never stop on the Ctrl-C below: it gets the default back.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        wait_listening(port, server)
        train_in(
            tmp_path / "r",
            "cliffwalk",
            "--method",
            "q",
            "--episodes",
            "10",
            "--connect",
            f"rerun+http://127.0.0.1:{port}/proxy",
        )
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=120)  # the viewer writes its --save file on the way out; slow under load
    got = received(tmp_path / "got.rrd")
    assert "/q/run_0/learn/state/cell" in got and "/q/run_0/policy" in got
    assert (tmp_path / "r" / "episodes.rrd").exists()  # and the file as always


@pytest.mark.slow
def test_a_viewer_sees_the_learning_curves_while_the_runs_still_learn(tmp_path, free_port):
    """Issue 33: the curves stream as each run finishes, not after the sweep. The viewer is
    stopped (and saves what it got) while train has many runs to go."""
    import signal
    import time

    port, got, out = free_port(), tmp_path / "got.rrd", tmp_path / "r"
    viewer = subprocess.Popen(
        [rerun_exe(), "--port", str(port), "--save", str(got)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    wait_listening(port, viewer)
    args = ["cartpole", "--method", "q", "--runs", "400", "--physics", "equations", "--workers", "1"]
    proc = start(
        *args, "--connect", f"rerun+http://127.0.0.1:{port}/proxy", "--out", str(out), stdout=subprocess.DEVNULL
    )
    try:
        t0 = time.time()
        while not ((out / "runs.csv").exists() and len((out / "runs.csv").read_text().splitlines()) > 10):
            assert proc.poll() is None and time.time() - t0 < 300, proc.stderr.read() if proc.poll() is not None else ""
            time.sleep(0.1)
        time.sleep(2)  # the stream's batching (a few hundred ms), with room under load
        viewer.send_signal(signal.SIGINT)
        viewer.wait(timeout=120)
        assert proc.poll() is None, "train ended before the viewer was stopped: too few runs to see 'live'"
    finally:
        proc.terminate()
        proc.wait(timeout=120)
        viewer.kill()
    curves = {e for e in received(got) if e.startswith("/curves/q/")}
    assert "/curves/q/run_0000" in curves and len(curves) >= 5, sorted(curves)


@pytest.mark.slow
def test_serve_hosts_a_grpc_server_and_a_web_viewer(tmp_path, free_port):
    import signal
    import time
    import urllib.request

    grpc, web = free_port(), free_port()
    proc = start(
        "cliffwalk",
        "--method",
        "q",
        "--runs",
        "60",
        "--record-runs",
        "60",
        "--record-every",
        "5",
        "--workers",
        "1",
        "--serve",
        "--grpc-port",
        str(grpc),
        "--web-port",
        str(web),
        "--out",
        str(tmp_path / "r"),
        stderr=subprocess.DEVNULL,
    )
    try:
        line = proc.stdout.readline()
        while "watch at" not in line:
            assert line, "train ended without serving"
            line = proc.stdout.readline()
        assert urllib.request.urlopen(f"http://127.0.0.1:{web}", timeout=10).status == 200
        t0 = time.time()  # a viewer that connects later gets what the server holds: wait for some
        while not [p for p in (tmp_path / "r").glob(".episodes.rrd.tmp*") if p.stat().st_size > 100_000]:
            assert proc.poll() is None and time.time() - t0 < 300
            time.sleep(0.1)
        viewer = subprocess.Popen(
            [rerun_exe(), f"rerun+http://127.0.0.1:{grpc}/proxy", "--save", str(tmp_path / "got.rrd")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(5)
        viewer.terminate()
        viewer.wait(timeout=30)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    assert any(e.startswith("/q/run_0/learn/") for e in received(tmp_path / "got.rrd"))


# --- Rerun's conventions ------------------------------------------------------------------------


@pytest.mark.slow
def test_series_are_named_with_units_and_the_recording_says_what_made_it(cartpole_rrd, tmp_path):
    _, data = read(cartpole_rrd / "episodes.rrd")
    names = {
        e.rsplit("/", 1)[1]: data[e]["SeriesLines:names"][0] for e in data if e.startswith("/bq-q/run_0/learn/state/")
    }
    assert names == {
        "x": ["x [m]"],
        "x_dot": ["x_dot [m/s]"],
        "theta": ["theta [rad]"],
        "theta_dot": ["theta_dot [rad/s]"],
    }
    assert data["/bq-q/run_0/learn/temperature"]["SeriesLines:names"][0] == ["Boltzmann temperature T"]
    run = {k: v[0][0] for k, v in data["/__properties/run"].items() if not k.startswith("rerun.")}
    assert (run["task"], run["physics"], run["seed"], run["methods"]) == ("cartpole", "mujoco", 0, "bq-q")
    assert "bqlmj.train cartpole" in run["command"] and "commit" in run
    assert "sim_time" in data["/bq-q/run_0/learn/state/x"]  # the cart-pole's steps are 0.02 s
    out = tmp_path / "mc"
    train_in(out, "mountaincar", "--method", "q", "--episodes", "3", "--test-episodes", "1")
    _, mc = read(out / "episodes.rrd")
    assert "step" in mc["/q/run_0/learn/state/x"] and "sim_time" not in mc["/q/run_0/learn/state/x"]


class _Log:
    def __init__(self):
        self.logged = {}

    def log(self, path, archetype, static=False):
        self.logged.setdefault(path, []).append(type(archetype).__name__)


def test_every_geom_type_is_drawn_or_refused_by_name():
    import mujoco

    from bqlmj.record import Recorder

    model = mujoco.MjModel.from_xml_string("""<mujoco><asset><mesh name="m" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/></asset>
      <worldbody><geom name="s" type="sphere" size=".1"/><geom name="c" type="cylinder" size=".1 .2"/>
      <geom name="e" type="ellipsoid" size=".1 .2 .3"/><geom name="b" type="box" size=".1 .1 .1"/>
      <geom name="k" type="capsule" size=".1 .2"/><geom name="mesh" type="mesh" mesh="m"/></worldbody></mujoco>""")
    rec = _Log()
    r = Recorder(rec, tasks.get("cartpole"), "q/run_0")
    for g, kind in enumerate(["Ellipsoids3D", "Cylinders3D", "Ellipsoids3D", "Boxes3D", "Capsules3D"]):
        r.log_geom(f"g{g}", model, g)
        assert rec.logged[f"g{g}"] == ["Transform3D", kind]
    with pytest.raises(ValueError, match="geom 'mesh' of the cartpole's model is a mesh, which the recording cannot"):
        r.log_geom("g5", model, 5)


@pytest.mark.slow
def test_serve_is_up_from_the_start_and_for_serve_for_after_the_run(tmp_path, free_port):
    import time
    import urllib.parse
    import urllib.request

    grpc, web = free_port(), free_port()
    out = tmp_path / "r"
    proc = start(
        "cliffwalk",
        "--method",
        "q",
        "--runs",
        "2",
        "--workers",
        "1",
        "--serve",
        "--serve-for",
        "6",
        "--grpc-port",
        str(grpc),
        "--web-port",
        str(web),
        "--out",
        str(out),
        stderr=subprocess.DEVNULL,
    )
    line = proc.stdout.readline()
    assert "watch at" in line, line
    assert not (out / "runs.csv").exists()  # up before the first run
    url = line.split("watch at ")[1].split()[0]
    assert url == f"http://127.0.0.1:{web}/?url=" + urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
    text = line
    while "results:" not in text:
        more = proc.stdout.readline()
        assert more, "train ended without its summary"
        text += more
    t0 = time.time()
    assert proc.poll() is None  # the run is over; the viewer stays up
    assert urllib.request.urlopen(url, timeout=10).status == 200
    assert proc.wait(timeout=60) == 0 and 3 < time.time() - t0 < 30


def test_a_busy_serve_port_is_refused_before_any_run(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("0.0.0.0", 0))
        s.listen()
        port = s.getsockname()[1]
        p = train(
            "cliffwalk",
            "--method",
            "q",
            "--runs",
            "2",
            "--serve",
            "--grpc-port",
            str(port),
            "--out",
            str(tmp_path / "r"),
            timeout=300,
        )
    assert p.returncode == 2 and f"--grpc-port {port} is in use" in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "r" / "runs.csv").exists()


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM to the group"])
def test_a_stop_during_the_viewers_wait_leaves_no_temporary_file(tmp_path, how):
    """--connect to a viewer that never answers: the recording blocks in Rerun (connecting, then
    the flush's FLUSH_TIMEOUT); a Ctrl-C or a SIGTERM to the process group then must leave no
    .episodes.rrd.tmp<pid> behind (it was left before): a whole file is kept, a cut one deleted."""
    import os
    import signal
    import time

    import socket

    out = tmp_path / "run"
    mute = socket.socket()  # a viewer that never answers: it takes the connection, says nothing
    mute.bind(("127.0.0.1", 0))
    mute.listen(8)
    url = f"rerun+http://127.0.0.1:{mute.getsockname()[1]}/proxy"
    p = start(
        "cliffwalk",
        "--method",
        "q",
        "--runs",
        "2",
        "--episodes",
        "20",
        "--connect",
        url,
        "--out",
        str(out),
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
        list(out.glob(".episodes.rrd.tmp*"))
        and (out / "runs.csv").exists()
        and len((out / "runs.csv").read_text().splitlines()) == 3
    ):
        assert p.poll() is None, p.communicate()
        time.sleep(0.05)
    time.sleep(1.5)  # well inside the viewer wait (10 s)
    assert p.poll() is None, "the run ended before the stop: the wait was not reached"
    if how == "SIGINT":
        p.send_signal(signal.SIGINT)
    else:
        os.killpg(p.pid, signal.SIGTERM)
    p.communicate(timeout=60)
    mute.close()
    assert p.returncode == (130 if how == "SIGINT" else 143)
    assert not list(out.glob(".*.tmp*"))
    if (out / "episodes.rrd").exists():
        from bqlmj.record import readable

        assert readable(out / "episodes.rrd")


def test_check_recording_finds_a_file_without_data(tmp_path):
    """A 16-byte header-only .rrd (and a recording with nothing logged) passed as having no
    problem: a viewer shows nothing there."""
    import rerun as rr

    rec = rr.RecordingStream("check", recording_id="empty")
    rec.save(str(tmp_path / "empty.rrd"))
    rec.flush()
    rec.disconnect()
    whole = tmp_path / "with-data.rrd"
    rec = rr.RecordingStream("check", recording_id="data")
    rec.save(str(whole))
    rec.log("x", rr.Points2D([[0, 0]]), static=True)
    rec.flush()
    rec.disconnect()
    (tmp_path / "header.rrd").write_bytes(whole.read_bytes()[:16])
    assert check_recording(whole) == []
    for name in ("empty.rrd", "header.rrd"):
        problems = check_recording(tmp_path / name)
        assert len(problems) == 1 and "holds no recorded data" in problems[0], (name, problems)


def test_the_no_viewer_notice_is_a_line_of_its_own_beside_the_progress_bar(tmp_path, free_port):
    """--connect to a port where no viewer listens: the notice is not written onto the progress
    bar's line (before: '... 0/1 [00:00<?, ?run/s]bqlmj.train: no viewer listens ...')."""
    args = [
        "cliffwalk",
        "--method",
        "q",
        "--runs",
        "1",
        "--episodes",
        "5",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "r"),
    ]
    p = train(*args, "--connect", f"rerun+http://127.0.0.1:{free_port()}/proxy", timeout=300)
    assert p.returncode == 0, p.stderr
    segments = re.split(r"[\r\n]", p.stderr)
    notice = [s for s in segments if "no viewer listens" in s]
    assert notice and all(s.startswith("bqlmj.train: no viewer listens") for s in notice), notice
