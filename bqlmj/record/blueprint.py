"""The blueprint a recording opens on: the learning curves (means and bands, then every run), then
the recorded runs' episodes."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

from bqlmj.record.stream import pairs

if TYPE_CHECKING:
    import rerun.blueprint as rrb

    from bqlmj.config import Config
    from bqlmj.tasks.spec import TaskSpec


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
