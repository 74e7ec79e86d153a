"""``--rows``: the per-run bookkeeping cost of ``train`` at 10^2, 10^3 and 10^4 tiny runs."""

from __future__ import annotations

import time


def row_overhead(sizes=(100, 1000, 10_000), executor="local", workers=2) -> list[tuple[int, float]]:
    """Wall time of ``train`` for N tiny cliff-walk runs (~0.05 ms of work each), in this
    process: what the bookkeeping costs per run as N grows (it must not grow)."""
    import tempfile
    from contextlib import redirect_stderr, redirect_stdout
    from io import StringIO
    from pathlib import Path

    from bqlmj.train import main as train

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            t0 = time.perf_counter()
            with redirect_stdout(StringIO()), redirect_stderr(StringIO()):
                code = train(
                    [
                        "cliffwalk",
                        "--method",
                        "q",
                        "--runs",
                        str(n),
                        "--episodes",
                        "1",
                        "--max-steps",
                        "2",
                        "--test-max-steps",
                        "1",
                        "--no-record",
                        "--workers",
                        str(workers),
                        "--executor",
                        executor,
                        "--out",
                        str(Path(tmp) / f"{executor}{n}"),
                    ]
                )
            assert code == 0, f"train failed on {n} runs"
            out.append((n, time.perf_counter() - t0))
    return out


def print_row_overhead(executor):
    rows = row_overhead(executor=executor)
    print(f"{executor} executor, 2 workers: wall time of train for N tiny cliff-walk runs")
    for i, (n, wall) in enumerate(rows):
        marginal = (
            ""
            if i == 0
            else (
                f"   {(wall - rows[i - 1][1]) / (n - rows[i - 1][0]) * 1e3:.3f} ms per added run "
                f"({rows[i - 1][0]} -> {n})"
            )
        )
        print(f"  N = {n:>6}: {wall:7.2f} s{marginal}")


def print_rows() -> None:
    print_row_overhead("local")
    try:
        import ray  # noqa: F401
    except ImportError:
        print("ray executor: not installed (pip install 'bqlmj[ray]')")
    else:
        print_row_overhead("ray")
