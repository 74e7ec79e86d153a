"""Speed of bqlmj's learning loop against baselines measured in the same process.

Cart-pole, 162 boxes, 5 forces, Boltzmann selection at the cart-pole's default
temperature (printed). Reports steps/s of:

1. a plain Python Q-learner over Gymnasium's CartPole-v1 (the baseline);
2. bqlmj's compiled Q-learning loop, and its ratio to (1) (target >= 100x);
2b. the yardsticks: hand-written single-purpose numba loops of Q-learning and of backward
   Sarsa on the cart-pole (``analysis/bench/yardsticks.py``: nothing imported from bqlmj, the
   state in locals, the constants as literals, no generality, no fault checks, no traces),
   and bqlmj's ``q`` and ``bq-sarsa`` through ``learner.run`` as a ratio to each (target
   >= 0.9x). Both take the same random streams and must give the same trial lengths, checked;
3. bqlmj's backward and enhanced methods, as a ratio to (2) (target: no more than 2x slower);
4. the MuJoCo floor on each task's model: a numba loop of only the calls a step needs (the
   stages of mj_forward and Euler by hand, ``analysis/bench/yardsticks.py``), a bare ``mj_step`` loop, and
   bqlmj's Q-learning on ``physics=mujoco`` and ``mujoco-native``, alternating, as ratios to the
   floor (target >= 0.8x);
5. a recorded run against the same run unrecorded (the recording's cost).

``--vector`` instead measures the vector envs (``gym.make_vec(...,
vectorization_mode="vector_entry_point")``) at N = 1024, random actions: the cart-pole
against Gymnasium's own ``CartPoleVectorEnv`` (numpy; target >= 2x) and a
``SyncVectorEnv`` of the single envs, the mountain car against a numpy vectorization of
Eq. (12) written here (target >= 2x).

``--mujoco`` measures (4) alone.

``--rows`` instead measures ``train``'s bookkeeping per run at 10^2, 10^3 and 10^4 tiny
runs, on the local executor and on Ray.

Run: ``python -m analysis.bench [--seconds S]``. Timings move 15-35% between runs on a
shared 2-core machine: compare ratios, not absolute figures.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Callable

from analysis.bench.floor import print_mujoco
from analysis.bench.live import print_live_cost
from analysis.bench.loops import print_loops
from analysis.bench.rows import print_rows
from analysis.bench.vector import print_vector
from bqlmj.results import atomic_write

# The modes: name -> (its --flag's help, or None for the default mode; what it measures and prints,
# given --seconds). A new mode is its module and one line here.
MODES: dict[str, tuple[str | None, Callable[[float], None]]] = {
    "loops": (None, print_loops),
    "live": ("instead: what streaming the learning curves costs train", lambda s: print_live_cost()),
    "vector": ("instead: the vector cart-pole against SyncVectorEnv at N = 1024", print_vector),
    "mujoco": ("instead: the MuJoCo floor against bqlmj's MuJoCo physics", print_mujoco),
    "rows": (
        "instead: the per-run bookkeeping cost of train at 10^2, 10^3, 10^4 runs (local and Ray)",
        lambda s: print_rows(),
    ),
}


SPEED_DOC = Path(__file__).resolve().parents[2] / "docs" / "speed.md"


def markers(mode: str) -> tuple[str, str]:
    """The comments around a mode's generated block in docs/speed.md."""
    return f"<!-- bench:{mode}:start -->", f"<!-- bench:{mode}:end -->"


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self):
        for s in self.streams:
            s.flush()


def block(mode: str, argv: list[str], output: str, loads: tuple[float, float], when: str) -> str:
    """A mode's block of docs/speed.md: the command, its date, the machine's CPUs and load, the
    versions, and the bench's report as it printed it."""
    from importlib.metadata import version

    start, end = markers(mode)
    versions = ", ".join(f"{n} {version(n)}" for n in ("numpy", "numba", "mujoco", "gymnasium"))
    return (
        f"{start}\n"
        f"Written by `python -m analysis.bench {' '.join(argv)}`, {when}, on {os.cpu_count()} CPUs (load "
        f"average {loads[0]:.2f} at the start, {loads[1]:.2f} at the end); Python {platform.python_version()}, "
        f"{versions}. Generated: run it again rather than edit it.\n\n"
        f"```text\n{output.rstrip()}\n```\n{end}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="time per measurement")
    ap.add_argument(
        "--write",
        nargs="?",
        type=Path,
        const=SPEED_DOC,
        metavar="PAGE",
        help="also write the report into PAGE (default: docs/speed.md) between its bench:MODE markers",
    )
    for name, (helps, _) in MODES.items():
        if helps is not None:
            ap.add_argument(f"--{name}", action="store_true", help=helps)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        ap.error(f"--seconds must be a positive number, got {args.seconds}")
    asked = [m for m, (helps, _) in MODES.items() if helps is not None and getattr(args, m)]
    if len(asked) > 1:  # one mode a run: two would silently run one of them
        print(
            f"analysis.bench: error: --{asked[0]} and --{asked[1]} are two modes: run them one at a time",
            file=sys.stderr,
        )
        return 2
    mode = args.mode = asked[0] if asked else "loops"
    if args.write is None:
        measure(args)
        return 0
    start, end = markers(mode)
    try:
        text = args.write.read_text()
    except OSError as e:
        print(f"analysis.bench: error: --write {args.write}: {e.strerror or e}", file=sys.stderr)
        return 2
    if text.count(start) != 1 or text.count(end) != 1 or text.index(start) > text.index(end):
        print(f"analysis.bench: error: --write {args.write} has no one {start} ... {end} block", file=sys.stderr)
        return 2
    when, load0 = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    buf = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, buf)):
        measure(args)
    new = block(mode, argv, buf.getvalue(), (load0, os.getloadavg()[0]), when)
    old = text[text.index(start) : text.index(end) + len(end)]
    try:
        atomic_write(args.write, text.replace(old, new))  # the page as it was, or with the new block: never half
    except OSError as e:
        print(f"analysis.bench: error: cannot write {args.write}: {e.strerror or e}", file=sys.stderr)
        return 1
    print(f"analysis.bench: wrote the {mode} block of {args.write}", file=sys.stderr)
    return 0


def measure(args: argparse.Namespace) -> None:
    MODES[args.mode][1](args.seconds)


if __name__ == "__main__":
    sys.exit(main())
