"""``--live``: what streaming the learning curves to the recording costs ``train``."""

from __future__ import annotations

import time

import numpy as np


def live_cost(runs: int = 400, rounds: int = 3, workers: int = 1) -> dict[str, list[float]]:
    """Wall time of ``train mountaincar --method q`` (equations, ``workers``) for ``runs`` runs,
    with --no-record (the baseline) and with --record-runs 0 (the recording open from the start:
    every run's learning curve logged as its row arrives, the streaming that a viewer sees,
    no run re-recorded), alternating, each in a fresh process and folder."""
    import subprocess
    import sys
    import tempfile

    base = ["mountaincar", "--method", "q", "--runs", str(runs), "--physics", "equations", "--workers", str(workers)]
    ways = {"--no-record": ["--no-record"], "curves streamed (--record-runs 0)": ["--record-runs", "0"]}
    out: dict[str, list[float]] = {k: [] for k in ways}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            for name, extra in ways.items():
                t0 = time.perf_counter()
                cmd = [sys.executable, "-m", "bqlmj.train", *base, *extra, "--out", f"{tmp}/{r}{len(extra)}"]
                subprocess.run(cmd, check=True, capture_output=True)
                out[name].append(time.perf_counter() - t0)
    return out


def print_live_cost():
    runs = 400
    for workers in (1, 2):
        t = live_cost(runs, workers=workers)
        print(f"train mountaincar --method q, {runs} runs, equations, {workers} worker(s): wall s (fresh processes)")
        for name, walls in t.items():
            print(f"  {name:<36}" + "  ".join(f"{w:6.2f}" for w in walls) + f"   median {np.median(walls):.2f}")
        a, b = (np.median(w) for w in t.values())
        print(f"  streaming the curves: {(b - a) / runs * 1e3:+.2f} ms a run ({b / a:.3f}x the wall time)")
