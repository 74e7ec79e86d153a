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

from bqlmj.record.blueprint import blueprint, curves_view, live_blueprint
from bqlmj.record.check import PER_BATCH, PRIMARY, check_recording
from bqlmj.record.recorder import MEAN_COLOURS, PALETTE, Recorder, drawn_geoms
from bqlmj.record.stream import (
    DEFAULT_VIEWER,
    RECORDING_ID,
    Recording,
    log_curve,
    log_mean,
    mean_path,
    open_recording,
    pairs,
    properties,
    readable,
    serve,
)

__all__ = [
    "DEFAULT_VIEWER",
    "MEAN_COLOURS",
    "PALETTE",
    "PER_BATCH",
    "PRIMARY",
    "RECORDING_ID",
    "Recorder",
    "Recording",
    "blueprint",
    "check_recording",
    "curves_view",
    "drawn_geoms",
    "live_blueprint",
    "log_curve",
    "log_mean",
    "mean_path",
    "open_recording",
    "pairs",
    "properties",
    "readable",
    "serve",
]
