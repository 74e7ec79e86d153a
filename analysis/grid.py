"""The bit-identity grid: ``python -m analysis.grid`` checks that the code gives the results it gave.

Every task x method x physics, and every MuJoCo physics variant (with ``q`` and ``bq-sarsa``
on ``mujoco-native``, and on ``mujoco`` where the variant allows it), under the ``uncalibrated``
preset (the tasks' own defaults: a calibration that changes the presets' values moves no digest),
and each reading the presets choose among (``READINGS``: the test policy, the starts, the
integration, degrees, BQSA's forward update, replay after a cut-off), is run on a small
budget; each cell's digest is the sha256 of its runs' metrics and learning curves (times left
out). Beside them, every backend's own trajectory: 3000 steps of random actions from the
task's random starts, restarted on termination, hashed state by state, so that a change of
the last bit of a state shows even where no box boundary moves.

``analysis/grid.json`` holds the digests of the code that wrote it. ``--check`` (the default)
compares and names every cell that differs (exit 1); ``--write`` writes the file anew, for a
change that must move the results (say which and why in its commit); ``--cells N`` checks
every N-th cell only (the fast test tier). A change that claims to keep the results cites this
check.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from analysis.store import has_physics

GRID = Path(__file__).with_name("grid.json")
SEED = 20131
RUNS = 2
METHODS = ("q", "sarsa", "adaptive-q", "sa-q", "eql", "esl")
BUDGET = {
    "cliffwalk": {},
    "mountaincar": {"episodes": 30, "test_episodes": 8},
    "cartpole": {"episodes": 40, "max_steps": 5000},
}
VARIANT_METHODS = ("q", "bq-sarsa")
PRESET = "uncalibrated"
# (task, method, physics, overrides): the readings a preset may choose, each on one cell
READINGS = (
    ("cliffwalk", "q", "equations", (("test_policy", "boltzmann"),)),
    ("cliffwalk", "bq-q", "equations", (("learn_starts", "per-run"),)),
    ("cliffwalk", "bq-sarsa", "equations", (("sarsa_forward", "eq9"),)),
    ("mountaincar", "bq-q", "equations", (("replay_cutoff", True),)),
    ("mountaincar", "q", "equations", (("starts", "valley"), ("test_policy", "boltzmann"))),
    ("mountaincar", "q", "mujoco-native", (("test_starts", "rest"),)),
    ("cartpole", "q", "equations", (("integrator", "semi-implicit"),)),
    ("cartpole", "bq-sarsa", "mujoco", (("integrator", "semi-implicit"),)),
    ("cartpole", "q", "equations", (("angle_unit", "deg"),)),
)
STEPS = 3000  # of a backend's trajectory


def cells() -> list[tuple]:
    """(task, method, physics, variant) of every cell, then (task, method, physics, overrides) of
    each reading's, in a fixed order."""
    from bqlmj import tasks, variants

    out = []
    for name in tasks.names():
        spec = tasks.get(name)
        for physics in spec.physics.choices:
            for base in METHODS:
                for method in (base, "bq-" + base):
                    out.append((name, method, physics, ""))
        for v in spec.physics.variants.values():
            for physics in ("mujoco", "mujoco-native"):
                try:
                    variants.check(spec, v.name, physics)
                except ValueError:
                    continue
                out += [(name, m, physics, v.name) for m in VARIANT_METHODS]
    return out + list(READINGS)


def trajectories() -> list[tuple[str, str, str]]:
    """(task, physics, variant) of every backend with dynamics (the cliff walk has none)."""
    return sorted({(t, p, v) for t, _, p, v in cells() if has_physics(t) and isinstance(v, str)})


def cell_id(cell) -> str:
    *head, last = cell
    tail = [last] if isinstance(last, str) else [f"{k}={v}" for k, v in last]
    return "/".join(x for x in (*head, *tail) if x)


def _config(task, method, physics, last):
    from bqlmj.config import default_config

    over = {"variant": last} if isinstance(last, str) else dict(last)
    return default_config(task, method, preset=PRESET, physics=physics, **over)


def _sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def run_digest(cell) -> str:
    """sha256 of RUNS runs of the cell: their metrics (no times) and learning curves."""
    from bqlmj.learner import make_task, run

    task = cell[0]
    cfg = _config(*cell).replace(**BUDGET[task])
    t = make_task(cfg)
    rows = []
    for k in range(RUNS):
        r = run(cfg, k, SEED, t, curve=True)
        r.pop("time_s")
        rows.append(r)
    return _sha(rows)


def trajectory_digest(task: str, physics: str, variant: str) -> str:
    """sha256 of every state of STEPS steps of the backend under random actions (run 0's
    per-run physics for a noisy or randomized variant), from the task's random starts."""
    from bqlmj.learner import make_task, run_rng

    cfg = _config(task, "q", physics, variant)
    t = make_task(cfg).for_run(SEED, 0)
    rng = run_rng(SEED, 0)
    state = np.zeros(t.state_dim)
    t.reset(rng, state)
    states = np.zeros((STEPS, t.state_dim))
    actions = rng.integers(0, t.n_actions, STEPS)
    for i in range(STEPS):
        _, terminated = t.step(state, int(actions[i]), t.p)
        states[i] = t.sense(state, t.p)
        if terminated:
            t.reset(rng, state)
    if t.backend is not None:
        t.backend.check()
    return hashlib.sha256(states.tobytes()).hexdigest()


def digests(every: int = 1, progress=None) -> dict[str, str]:
    """Every N-th cell's and trajectory's digest, by id."""
    out = {}
    todo = [("run", c) for c in cells()] + [("trajectory", t) for t in trajectories()]
    for i, (kind, item) in enumerate(todo):
        if i % every:
            continue
        ident = f"{kind}:{cell_id(item)}"
        out[ident] = run_digest(item) if kind == "run" else trajectory_digest(*item)
        if progress:
            progress(ident)
    return out


def read_grid(path: Path) -> dict[str, str]:
    """The committed digests: a JSON object of this grid's cell ids (``run:...``, ``trajectory:...``)
    to sha256 hex digests; ValueError naming the file for anything else (missing, garbage, another
    shape, another grid's ids)."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ValueError(f"{path} cannot be read as digests ({getattr(e, 'strerror', None) or e})") from None
    hexdigest = set("0123456789abcdef")
    ok = (
        isinstance(doc, dict)
        and doc
        and all(
            isinstance(k, str)
            and k.startswith(("run:", "trajectory:"))
            and isinstance(v, str)
            and len(v) == 64
            and set(v) <= hexdigest
            for k, v in doc.items()
        )
    )
    if not ok:
        raise ValueError(f"{path} is not a grid of digests (cell id -> sha256), as --write writes it")
    return doc


def compare(found: dict, committed: dict) -> list[str]:
    """The ids whose digest differs from the committed one, or that the file lacks."""
    return [k for k, v in found.items() if committed.get(k) != v]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.grid", description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help=f"write {GRID.name} anew from this code")
    ap.add_argument("--cells", type=int, default=1, metavar="N", help="every N-th cell only (default: all)")
    ap.add_argument("--grid", type=Path, default=GRID, help="the digests to check against (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.cells < 1 or (args.write and args.cells != 1):
        print("analysis.grid: error: --cells must be >= 1, and --write takes every cell", file=sys.stderr)
        return 2
    committed = None
    if not args.write:  # the file is read before any cell runs: a bad one costs no minutes
        try:
            committed = read_grid(args.grid)
        except ValueError as e:
            print(f"analysis.grid: error: {e}", file=sys.stderr)
            return 2
    found = digests(args.cells, progress=lambda ident: print(ident, file=sys.stderr, flush=True))
    if args.write:
        from analysis.common import atomic

        atomic(args.grid, json.dumps(found, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(found)} digests to {args.grid}")
        return 0
    bad = compare(found, committed)
    print(f"{len(found) - len(bad)} of {len(found)} cells bit-identical to {args.grid.name}")
    for k in bad:
        print(f"  differs: {k}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
