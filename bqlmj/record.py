"""Rerun recordings of learning runs, for headless review: ``rerun episodes.rrd``.

Entity paths (``P = {method}/run_{k}``, ``E = P/{learn|test}``: one subtree per phase, its
recorded episodes on the ``episode`` timeline):

- ``E/scene/...``: the 3D scene from the MJCF geometry, posed per step by MuJoCo's own
  kinematics (cart-pole: rail, cart, pole; mountain car: track arc, wall, flag, car);
  the cliff walk: the grid (cliff red, goal green), ``E/scene/agent`` and ``E/scene/path``.
- ``E/state/<variable>``, ``E/action``, ``E/reward``, ``E/temperature``, ``E/td_error``,
  ``E/index`` (box or cell), ``E/q/a<i>`` (Q-values of the visited state, from the table
  at the episode's end): scalar series, one row per recorded step.
- ``P/metrics/{learn,test}/{length,return}``: every episode of the run, on ``episode``.
- ``P/q_table``: the Q-table (states x actions) at each recorded learning episode.
- ``P/policy``: the greedy policy at the end (cliff: arrows; mountain car: 11 x 11 map).

Timelines: ``step`` (the phase's step count from its first episode, so recorded episodes
follow one another), ``episode`` and, for the cart-pole only (a step is 0.02 s),
``sim_time``. Every series is named with its unit (``x [m]``). The
recording's properties (``/__properties/run``) hold the task, physics, preset, variant,
methods, runs, seed, command, bqlmj's version and commit. Per-step data goes through
``send_columns``; a blueprint is stored in the file. Nothing here spawns a viewer. Geoms
are drawn as boxes, capsules, cylinders, spheres and ellipsoids (planes left out); a model
with any other type is refused by name.

Which episodes: the first learning episode, every ``every``-th, the last (for the
cart-pole the successful trial), and the first ``tests`` test episodes; each up to
``max_rows`` steps (the cart-pole's 120,000-step success trial: its first 3,000 steps,
one simulated minute).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import numpy as np

from bqlmj.kernel import TR_ACTION, TR_DELTA, TR_INDEX, TR_REWARD, TR_TEMP

if TYPE_CHECKING:
    from typing import TypeAlias

    import rerun as rr
    import rerun.blueprint as rrb

    from bqlmj.config import Config
    from bqlmj.kernel import Phase
    from bqlmj.learner import Learner
    from bqlmj.tasks.spec import TaskSpec

    Stream: TypeAlias = "rr.RecordingStream | Recording"  # where a recording's calls go


# Series colours, far apart in hue and lightness (Tableau 10): no two series of a view alike.
PALETTE = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)  # fmt: skip
MEAN_COLOURS = {False: PALETTE[0], True: PALETTE[3]}  # the live means: a base method blue, its backward one red


class Recorder:
    """Collects traces of chosen episodes of one run and logs them to a RecordingStream."""

    rec: Stream
    spec: TaskSpec  # the task's
    prefix: str  # the entity path of the run's episodes (<method>/run_<k>)
    every: int  # a learning episode every ``every`` is traced
    last: int | None  # and this one
    tests: int  # the first ``tests`` test episodes are traced
    max_rows: int  # a trace's most steps

    def __init__(
        self,
        rec: Stream,
        spec: TaskSpec,
        prefix: str,
        every: int = 50,
        last: int | None = None,
        tests: int = 3,
        max_rows: int = 3000,
    ) -> None:
        self.rec, self.spec, self.prefix = rec, spec, prefix
        self.every, self.last, self.tests, self.max_rows = every, last, tests, max_rows
        self.logged: list[str] = []  # the recorded episodes, as P/{learn|test}/ep_NNNNN
        self._static: set[str] = set()  # entities whose static parts (series names, geoms) are logged
        self._kin: tuple[Any, Any, list[int]] | None = None  # (model, its own data, the posed bodies)

    # --- the protocol's hooks --------------------------------------------------------
    def wants(self, kind: str, n: int) -> list[int]:
        if kind == "test":
            featured = self.spec.presentation.featured_test
            return sorted(
                set(range(min(self.tests, n))) | ({featured} if featured is not None and featured < n else set())
            )
        eps = set(range(0, n, self.every))
        if self.last is not None and self.last < n:
            eps.add(self.last)
        return sorted(eps)

    def rows(self, max_steps: int) -> int:
        return min(self.max_rows, max_steps)

    def episode(self, kind: str, episode: int, trace: np.ndarray, learner: Learner, first_step: int = 0) -> None:
        """Episode ``episode`` of phase ``kind``, whose first step is the phase's ``first_step``-th."""
        import rerun as rr

        path = f"{self.prefix}/{kind}"
        n, dim = trace.shape[0], len(self.spec.physics.state_names)
        steps = first_step + np.arange(n)
        indexes = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("episode", sequence=np.full(n, episode))]
        if self.spec.presentation.time_unit == "s":  # simulated seconds only where a step is a span of time
            indexes.insert(1, rr.TimeColumn("sim_time", duration=steps * self.spec.physics.dt))
        end = (first_step + n, episode)  # where the episode's lines break: the next recorded one is apart
        units = self.spec.presentation.state_units or ("",) * dim
        for i, (name, unit) in enumerate(zip(self.spec.physics.state_names, units)):
            self.series(f"{path}/state/{name}", f"{name} [{unit}]" if unit else name, indexes, trace[:, i], end)
        actions = trace[:, dim + TR_ACTION]
        if self.spec.presentation.action_values:  # the action in the task's units (the force in N, F)
            actions = np.asarray(self.spec.presentation.action_values, dtype=np.float64)[actions.astype(np.int64)]
        self.series(f"{path}/action", self.spec.presentation.action_label, indexes, actions, end)
        for name, label, col in (
            ("reward", "reward", TR_REWARD),
            ("temperature", "Boltzmann temperature T", TR_TEMP),
            ("td_error", "TD error", TR_DELTA),
            ("index", "tabular state (index)", TR_INDEX),
        ):
            self.series(f"{path}/{name}", label, indexes, trace[:, dim + col], end)
        q = learner.Q[trace[:, dim + TR_INDEX].astype(np.int64)]
        for a in range(q.shape[1]):
            self.series(f"{path}/q/a{a}", f"Q(s, a{a})", indexes, q[:, a], end)
        self.rec.set_time("step", sequence=first_step)  # what a scene logs once an episode: at its start
        self.rec.set_time("episode", sequence=episode)
        states = learner.task.to_si(trace[:, :dim])
        # The state after the last step (the goal reached, the pole fallen), where the trace holds the
        # whole episode: the traced episode ran alone, so the run's state is its last.
        last = learner.task.to_si(learner.run.state[None, :dim])[0] if n < self.max_rows else None
        self.log_scene(f"{path}/scene", indexes, states, learner, last)
        if kind == "test" and episode == self.spec.presentation.featured_test:  # drawn with the policy
            self.log_scene(f"{self.prefix}/policy/featured", indexes, states, learner, last)
        if kind == "learn":
            self.rec.set_time("episode", sequence=episode)
            self.rec.log(f"{self.prefix}/q_table", rr.Tensor(learner.Q, dim_names=("state", "action")))
        self.logged.append(f"{path}/ep_{episode:05d}")  # a name of the episode, not an entity

    def series(
        self,
        path: str,
        name: str,
        indexes: Sequence[rr.TimeColumn],
        values: np.ndarray,
        end: tuple[int, int] | None = None,
    ) -> None:
        """A scalar series named ``name`` (with its unit) in the viewer's legend, in a colour of its
        own (PALETTE, by the order series first appear); with ``end`` = (step, episode), the line
        breaks there (a Clear), so no line is drawn across to the next recorded episode."""
        import rerun as rr

        if path not in self._static:
            self._static.add(path)
            color = PALETTE[len(self._static) % len(PALETTE)]
            self.rec.log(path, rr.SeriesLines(names=name, colors=[color]), static=True)
        self.rec.send_columns(path, indexes, rr.Scalars.columns(scalars=values))
        if end is not None:
            self.rec.set_time("step", sequence=end[0])
            self.rec.set_time("episode", sequence=end[1])
            self.rec.log(path, rr.Clear(recursive=False))

    def phase(self, kind: str, phase: Phase, learner: Learner) -> None:
        import rerun as rr

        idx = [rr.TimeColumn("episode", sequence=np.arange(phase.steps.size))]
        unit = self.spec.presentation.episode_name
        for name, label, values in (
            ("length", f"{kind} {unit}: length [steps]", phase.steps),
            ("return", f"{kind} {unit}: return", phase.returns),
        ):
            self.series(f"{self.prefix}/metrics/{kind}/{name}", label, idx, values.astype(np.float64))
        if self.spec.presentation.draw_policy is not None:
            self.spec.presentation.draw_policy(self.rec, f"{self.prefix}/policy", learner.Q)

    # --- the scene ------------------------------------------------------------------------
    def log_scene(
        self,
        path: str,
        indexes: Sequence[rr.TimeColumn],
        states: np.ndarray,
        learner: Learner,
        last: np.ndarray | None = None,
    ) -> None:
        """The task's own drawing, or the run's MJCF model (the one its MuJoCo physics steps,
        a physics variant's or ``--model-file``; else the task's own) posed per step by
        MuJoCo's kinematics from the task's state mapping; ``states`` in SI units, ``last`` the
        state after the last step (None where the trace was cut), for a drawing's path."""
        if self.spec.presentation.draw_scene is not None:
            self.spec.presentation.draw_scene(self.rec, path, indexes, states, last)
            return
        import mujoco
        import rerun as rr

        model, data, bodies = self.kinematics(learner)
        for b in range(model.nbody) if path not in self._static else ():
            for g in range(model.ngeom):
                if model.geom_bodyid[g] == b and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE:  # (the floor)
                    self.log_geom(f"{path}/{'world' if b == 0 else model.body(b).name}/{model.geom(g).name}", model, g)
        self._static.add(path)
        poses: dict[int, tuple[list[Any], list[Any]]] = {b: ([], []) for b in bodies}
        from bqlmj.mujoco_backend import views

        params = self.spec.physics.params().constants()
        joints, actuators = views(self.spec, data)
        mj = self.spec.physics.mujoco
        assert mj is not None  # no draw_scene: the task is drawn from its MJCF model
        for s in states:
            mj.set(s, 0, params, joints, actuators)
            mujoco.mj_kinematics(model, data)
            for b in bodies:
                poses[b][0].append(data.xpos[b].copy())
                w, x, y, z = data.xquat[b]
                poses[b][1].append((x, y, z, w))
        for b, (pos, quat) in poses.items():
            self.rec.send_columns(
                f"{path}/{model.body(b).name}",
                indexes,
                rr.Transform3D.columns(translation=np.array(pos), quaternion=np.array(quat)),
            )

    def log_geom(self, path: str, model: Any, g: int) -> None:
        import mujoco
        import rerun as rr

        rgba = (np.asarray(model.geom_rgba[g]) * 255).astype(np.uint8)
        size, kind = model.geom_size[g], int(model.geom_type[g])
        G = mujoco.mjtGeom
        drawn = drawn_geoms()
        if kind not in drawn:
            raise ValueError(
                f"geom {model.geom(g).name or g!r} of the {self.spec.name}'s model is a "
                f"{G(kind).name.removeprefix('mjGEOM_').lower()}, which the recording cannot draw "
                f"(it draws {', '.join(sorted(drawn.values()))})"
            )
        w, x, y, z = model.geom_quat[g]
        self.rec.log(
            path,
            rr.Transform3D(translation=model.geom_pos[g], quaternion=rr.Quaternion(xyzw=(x, y, z, w))),
            static=True,
        )
        if kind == int(G.mjGEOM_BOX):
            self.rec.log(path, rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid"), static=True)
        elif kind == int(G.mjGEOM_CAPSULE):
            # MuJoCo's capsule runs along its local z from -size[1] to +size[1].
            self.rec.log(
                path,
                rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], translations=[[0, 0, -size[1]]]),
                static=True,
            )
        elif kind == int(G.mjGEOM_CYLINDER):  # radius size[0], half-length size[1] along z, centred
            self.rec.log(
                path,
                rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode="solid"),
                static=True,
            )
        else:  # a sphere (radius size[0]) or an ellipsoid (semi-axes size)
            half = [size[0]] * 3 if kind == int(G.mjGEOM_SPHERE) else size
            self.rec.log(path, rr.Ellipsoids3D(half_sizes=[half], colors=[rgba], fill_mode="solid"), static=True)

    def kinematics(self, learner: Learner) -> tuple[Any, Any, list[int]]:
        import mujoco

        backend = learner.task.backend
        model = backend.drawn if backend is not None else None  # MuJoCo physics: the model it steps, drawn
        if self._kin is None or (model is not None and self._kin[0] is not model):
            if model is None:  # equations physics: the task's own model (model files and variants need MuJoCo)
                from bqlmj.mujoco_backend import load_model

                model = load_model(self.spec)
            self._kin = (model, mujoco.MjData(model), list(range(1, model.nbody)))  # a data of its own
        return self._kin


def log_curve(rec: Stream, method: str, run: int, curve: Sequence[float] | np.ndarray) -> None:
    """A finished run's learning curve, its episodes' lengths in steps, one point per learning
    episode (the cart-pole: per trial) on the ``episode`` timeline, under
    ``curves/<method>/run_<k>``: logged as each run finishes, so a viewer watches the curves grow
    while the sweep learns."""
    import rerun as rr

    path = f"curves/{method}/run_{run:04d}"  # the legend names it run_<k>: no styling logged per run (3 ms
    steps = np.asarray(curve, dtype=np.float64)  # each, 6x the columns' cost, in the main process)
    rec.send_columns(
        path, [rr.TimeColumn("episode", sequence=np.arange(steps.size))], rr.Scalars.columns(scalars=steps)
    )


def drawn_geoms() -> dict[int, str]:
    """The MuJoCo geom types a recording draws, by name (planes, the floor, are left out)."""
    import mujoco

    G = mujoco.mjtGeom
    return {
        int(G.mjGEOM_BOX): "box",
        int(G.mjGEOM_CAPSULE): "capsule",
        int(G.mjGEOM_CYLINDER): "cylinder",
        int(G.mjGEOM_SPHERE): "sphere",
        int(G.mjGEOM_ELLIPSOID): "ellipsoid",
    }


def properties(rec: Stream, doc: dict[str, Any]) -> None:
    """The recording's properties, shown by the viewer: what made it (task, physics, preset,
    variant, methods, runs, seed, the command, bqlmj's version and commit)."""
    import rerun as rr

    variant = doc.get("variant") or ""
    rec.send_recording_name(f"bqlmj {doc.get('task')} ({doc.get('physics')}), seed {doc.get('seed')}")
    rec.send_property(
        "run",
        rr.AnyValues(
            task=doc.get("task") or "",
            physics=doc.get("physics") or "",
            preset=doc.get("preset") or "",
            variant=variant.get("name", "") if isinstance(variant, dict) else variant,
            seed=int(doc.get("seed", 0)),
            runs=int(doc.get("runs", 0)),
            methods=", ".join(doc.get("config", {})),
            command=" ".join(doc["command"]) if isinstance(doc.get("command"), list) else str(doc.get("command", "")),
            version=str((doc.get("versions") or {}).get("bqlmj") or ""),
            commit=str(doc.get("commit") or ""),
        ),
    )


DEFAULT_VIEWER = "rerun+http://127.0.0.1:9876/proxy"  # where a local `rerun` viewer listens
_SERVERS: list = []


RECORDING_ID = __import__("uuid").uuid4().hex  # this process's recording: the served stream and the run's


class Recording:
    """The run's recording: a RecordingStream to the file and, for a viewer (``--connect``'s URL or
    this process's ``--serve`` server), a second one to it, both with the application id ``bqlmj``
    and this process's RECORDING_ID (one recording in the viewer). Every call (``log``,
    ``send_columns``, ``set_time``, ...) goes to both; ``flush`` and ``disconnect`` to the file's
    only, and ``close_viewer`` ends the viewer's without waiting on a viewer that never answers
    (Rerun's disconnect then blocks for good): the file never depends on the viewer."""

    def __init__(self, file: rr.RecordingStream, viewer: rr.RecordingStream | None = None) -> None:
        self.file, self.viewer = file, viewer
        self._streams = (file,) if viewer is None else (file, viewer)

    def __getattr__(self, name: str) -> Callable[..., Any]:
        calls = [getattr(s, name) for s in self._streams]

        def both(*args: Any, **kwargs: Any) -> Any:
            out = [c(*args, **kwargs) for c in calls]
            return out[0]

        return both

    def flush(self, timeout_sec: float = 1e38) -> None:
        self.file.flush(timeout_sec=timeout_sec)

    def disconnect(self) -> None:
        self.file.disconnect()

    def close_viewer(self, wait: float = 2.0) -> None:
        """Disconnect the viewer's stream in a thread of its own, waiting at most ``wait`` s."""
        import threading

        if self.viewer is not None:
            t = threading.Thread(target=self.viewer.disconnect, name="bqlmj-viewer-close", daemon=True)
            t.start()
            t.join(wait)


def open_recording(path: Path, connect: str | None = None, serve: str | None = None) -> Recording:
    """The run's Recording: to the file ``path`` and also, with ``connect``, to the viewer at that
    gRPC URL, and, with ``serve`` (``serve()``'s gRPC URL), to this process's gRPC server."""
    import rerun as rr

    file = rr.RecordingStream("bqlmj", recording_id=RECORDING_ID)
    file.set_sinks(rr.FileSink(str(path)))
    sinks = [rr.GrpcSink(url) for url in (connect, serve) if url]
    if not sinks:
        return Recording(file)
    viewer = rr.RecordingStream("bqlmj", recording_id=RECORDING_ID)
    viewer.set_sinks(*sinks)
    return Recording(file, viewer)


def _port_free(port: int) -> bool:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def serve(grpc_port: int, web_port: int) -> tuple[str, str]:
    """Host a gRPC server (``rr.serve_grpc``) and a web viewer (``rr.serve_web_viewer``) in this
    process, for as long as it lives: (the server's gRPC URL, the URL that opens the web viewer
    connected to it, ``http://127.0.0.1:WEB/?url=<gRPC URL>``, Rerun's form). ValueError, before
    anything starts, if a port is taken."""
    import urllib.parse

    import rerun as rr

    for name, port in (("--grpc-port", grpc_port), ("--web-port", web_port)):
        if not _port_free(port):
            raise ValueError(f"{name} {port} is in use (another viewer or server?); choose a free port")
    # The server lives as long as its stream. Its stream is the run's recording (same application
    # and recording id, RECORDING_ID): the viewer sees one recording, not an empty "server" one.
    _SERVERS.append(rr.RecordingStream("bqlmj", recording_id=RECORDING_ID))
    url = rr.serve_grpc(grpc_port=grpc_port, recording=_SERVERS[-1])
    rr.serve_web_viewer(web_port=web_port, open_browser=False)  # (connect_to is read only to open a browser)
    return url, f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(url, safe='')}"


def readable(path: Path) -> bool:
    """Whether ``path`` is a whole recording: its footer, written last, is there and opens.
    (Reading every chunk is no better a check: the Python reader refuses some large chunks
    that ``rerun rrd verify`` accepts.)"""
    import warnings

    import rerun.chunk

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "RRD file has no footer" is a warning
            rerun.chunk.RrdReader(str(path))
    except Exception:  # noqa: BLE001 -- any failure to open means not whole
        return False
    return True


def pairs(configs: Iterable[Config]) -> dict[str, list[str]]:
    """The sweep's methods by their base method (``Config.base_method``), each with its backward
    one: {"q": ["q", "bq-q"], ...}."""
    out: dict[str, list[str]] = {}
    for c in configs:
        out.setdefault(c.base_method, []).append(c.method)
    return out


def mean_path(cfg: Config, version: int) -> str:
    return f"curves/mean/{cfg.base_method}/{cfg.method}/v{version:03d}"


def log_mean(
    rec: Stream, cfg: Config, version: int, runs: int, band: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
) -> None:
    """The mean learning curve of ``runs`` finished runs of a method (its ``Config``) and its 25-75% band (three
    lines; ``band``: ``results.curve_band``'s) as version ``version`` of
    ``curves/mean/<base>/<method>``, beside its base or backward method; the version before it
    hidden. A time series cannot be overwritten (the viewer averages the values logged at one
    episode), so each update is an entity of its own and the earlier one is hidden by its style."""
    import rerun as rr

    episode, mean, lo, hi = band
    method, colour = cfg.method, MEAN_COLOURS[cfg.backward]
    if version:
        hidden = rr.SeriesLines(names=["superseded"] * 3, visible_series=[False] * 3)
        rec.log(mean_path(cfg, version - 1), hidden, static=True)
    path = mean_path(cfg, version)
    names = [f"{method}: mean of {runs} runs", f"{method}: 25%", f"{method}: 75%"]
    rec.log(path, rr.SeriesLines(names=names, colors=[colour, colour + (110,), colour + (110,)], widths=[2.5, 1, 1]),
            static=True)  # fmt: skip
    rec.send_columns(
        path, [rr.TimeColumn("episode", sequence=episode)], rr.Scalars.columns(scalars=np.c_[mean, lo, hi])
    )


def curves_view(configs: Sequence[Config]) -> rrb.Tabs:
    """The learning curves on the ``episode`` timeline: first, per base method, the mean and band
    of it and its backward method on one plot (``curves/mean/<base>``); then one tab per method
    of every run's own curve (``curves/<method>``)."""
    import rerun.blueprint as rrb

    means = [
        rrb.TimeSeriesView(origin=f"curves/mean/{base}", name=f"{' and '.join(ms)}: steps per episode, mean and 25-75%")
        for base, ms in pairs(configs).items()
    ]
    runs = [
        rrb.TimeSeriesView(origin=f"curves/{c.method}", name=f"{c.method}: steps per episode, every run")
        for c in configs
    ]
    return rrb.Tabs(rrb.Grid(*means, name="mean and band"), *runs, name="learning curves")


def live_blueprint(configs: Sequence[Config]) -> rrb.Blueprint:
    """What the viewer shows while the runs learn: the learning curves, on ``episode``, followed."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(curves_view(configs), rrb.TimePanel(timeline="episode", play_state="following"))


def blueprint(spec: TaskSpec, paths: list[str], prefixes: list[str], configs: Sequence[Config] = ()) -> rrb.Blueprint:
    """The learning curves first (``curves_view``, when the sweep's ``configs`` are given), then one tab per
    recorded method, each with a tab per recorded phase of its first recorded
    run (the scene, state series and action, reward and TD error of its recorded episodes,
    one after another on the ``step`` timeline) and one with the run's per-episode metrics,
    Q-table and greedy policy; every tab names its method. ``paths``: the recorded episodes
    (``Recorder.logged``), ``prefixes``: the runs."""
    import rerun.blueprint as rrb

    mujoco_scene = spec.presentation.draw_scene is None
    view = rrb.Spatial3DView if mujoco_scene else rrb.Spatial2DView
    tabs = []
    for method in dict.fromkeys(p.split("/")[0] for p in prefixes):
        run = next(p for p in prefixes if p.split("/")[0] == method)
        kinds = [k for k in ("learn", "test") if any(p.startswith(f"{run}/{k}/") for p in paths)]
        phases = [
            rrb.Horizontal(
                view(origin=f"{run}/{k}/scene", name=f"{method} scene"),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin=f"{run}/{k}/state", name=f"{method} state"),
                    rrb.TimeSeriesView(
                        origin=f"{run}/{k}",
                        contents=[f"{run}/{k}/action", f"{run}/{k}/reward", f"{run}/{k}/td_error"],
                        name=f"{method} action, reward, TD",
                    ),
                ),
                name=f"{method} {k} episodes (step timeline)",
            )
            for k in kinds
        ]
        run_view = rrb.Horizontal(
            rrb.TimeSeriesView(origin=f"{run}/metrics", name=f"{method} per-episode metrics"),
            rrb.TensorView(origin=f"{run}/q_table", name=f"{method} Q-table"),
            rrb.TensorView(origin=f"{run}/policy", name=f"{method} greedy policy")
            if mujoco_scene
            else rrb.Spatial2DView(origin=f"{run}/policy", name=f"{method} policy"),
            name=f"{method} {run.split('/')[1]}",
        )
        tabs.append(rrb.Tabs(*phases, run_view, name=method))
    if configs:
        tabs.insert(0, curves_view(configs))
    # Open on the learning curves and the `episode` timeline, following its end: the per-episode views
    # (curves, metrics), the policy and each recorded episode's last state are drawn; a recorded
    # episode's steps play on the `step` timeline.
    timeline = "episode" if configs else "step"
    return rrb.Blueprint(
        rrb.Tabs(*tabs), rrb.TimePanel(timeline=timeline, play_state="following"), collapse_panels=True
    )


# Each batch's primary component: Rerun draws as many instances as it has entries, repeats a
# shorter component's last entry (clamping: one colour for all) and drops what a longer one has
# beyond (60 box centres with one size draw one box). Fields that are one per batch are left out.
PRIMARY = {
    "Boxes2D": "half_sizes", "Boxes3D": "half_sizes", "Ellipsoids3D": "half_sizes",
    "Points2D": "positions", "Points3D": "positions", "LineStrips2D": "strips", "LineStrips3D": "strips",
    "Arrows2D": "vectors", "Arrows3D": "vectors", "Capsules3D": "lengths", "Cylinders3D": "lengths",
}  # fmt: skip
PER_BATCH = {"draw_order", "fill_mode", "show_labels"}


def check_recording(path: str | Path) -> list[str]:
    """What a viewer would draw wrong in the recording at ``path``, read back with Rerun's own
    reader (a file saved by a stopped viewer, without a footer, reads too): every batch of boxes,
    points, lines, arrows and shapes with a per-instance component longer than its primary one
    (``PRIMARY``: Rerun draws that many and drops the rest; 60 box centres with one size is one box),
    and every view of the blueprint whose origin holds no data, and a file with no data at all (a
    header, an empty recording). Empty: nothing found."""
    import warnings

    from rerun.chunk import RrdReader

    problems, entities = [], set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "RRD file has no footer"
        reader = RrdReader(str(path))
        for store in reader.recordings():
            for ch in reader.stream(store=store):
                entities.add(ch.entity_path)
                rb = ch.to_record_batch()
                names = rb.schema.names
                for batch in {n.split(":")[0] for n in names if ":" in n} & set(PRIMARY):
                    cols = [n for n in names if n.startswith(batch + ":") and n.split(":")[1] not in PER_BATCH]
                    values = {n.split(":")[1]: rb.column(n).to_pylist() for n in cols}
                    primary = values.get(PRIMARY[batch])
                    for i in range(rb.num_rows):
                        counts = {n: len(v[i]) for n, v in values.items() if v[i] is not None}
                        drawn = len(primary[i]) if primary is not None and primary[i] is not None else 0
                        if counts and max(counts.values()) > drawn:
                            problems.append(f"{ch.entity_path}: {batch} row {i} draws {drawn} of {counts}")
                            break
        for store in reader.blueprints():
            for ch in reader.stream(store=store):
                rb = ch.to_record_batch()
                if "ViewBlueprint:space_origin" not in rb.schema.names:
                    continue
                for origin in rb.column("ViewBlueprint:space_origin").to_pylist():
                    o = "/" + (origin[0] if origin else "").lstrip("/")
                    if not any(e == o or e.startswith(o.rstrip("/") + "/") for e in entities):
                        problems.append(f"the blueprint's view of {o} shows no data")
    if not {e for e in entities if not e.startswith("/__")}:  # /__properties and the like: Rerun's own
        problems.insert(0, f"{path} holds no recorded data (no entity of its own in any recording)")
    return problems
