"""The trace recorder: the episodes a run traces (``Recorder``), logged with their scene,
series and policy; the series' colours."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from bqlmj.kernel import TR_ACTION, TR_DELTA, TR_INDEX, TR_REWARD, TR_TEMP

if TYPE_CHECKING:
    import rerun as rr

    from bqlmj.kernel import Phase
    from bqlmj.learner import Learner
    from bqlmj.record.stream import Stream
    from bqlmj.tasks.spec import TaskSpec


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
