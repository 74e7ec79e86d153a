"""What every analysis script writes and how it prints: CSV, JSON and PNG files written atomically,
the numbers' format, a task's metrics, the [runs] table of a design."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from bqlmj import tasks
from bqlmj.results import atomic_write


def flat_row(r: dict) -> dict:
    """A row with one value per cell: an interval (a pair under a name ending in ``ci``)
    becomes ``_lo``, ``_hi``; another pair ``_a``, ``_b`` (the claim's A and B); a longer
    sequence its items joined by "; "; None and NaN an empty cell."""
    out = {}
    for k, v in r.items():
        if isinstance(v, (tuple, list)) and len(v) == 2:
            lo, hi = ("_lo", "_hi") if k.endswith("ci") else ("_a", "_b")
            out[k + lo], out[k + hi] = ("" if x is None else x for x in v)
        elif isinstance(v, (tuple, list)):
            out[k] = "; ".join(map(str, v))
        else:
            out[k] = "" if v is None or (isinstance(v, float) and math.isnan(v)) else v
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    buf = io.StringIO()
    w = csv.DictWriter(buf, list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic(path, buf.getvalue())


def atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, text)


def save_png(fig, path: Path, dpi: int = 100, stamp: bool = False) -> None:
    """A matplotlib figure as a PNG at ``path``, atomically (a kill or a full disk leaves the earlier
    one), with no software stamp in it (``stamp``: matplotlib's, as the figures committed with one
    have it); the figure is closed."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=dpi, metadata=None if stamp else {"Software": None})
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)


def panel_grid(n: int, cols: int, size: tuple[float, float]):
    """A figure of ``n`` panels, at most ``cols`` to a row, each ``size`` inches (width, height), the
    spare ones of the last row hidden: (figure, panels as rows of axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(cols, n)
    rows = -(-n // cols)
    fig, panels = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False)
    for ax in panels.flat[n:]:
        ax.set_visible(False)
    return fig, panels


def shown(path: Path) -> str:
    """A path as a committed page names it: relative to the clone where it lies inside it (no
    machine's absolute path), else as given."""
    try:
        return Path(path).resolve().relative_to(Path(__file__).resolve().parent.parent).as_posix()
    except ValueError:
        return str(path)


def section_only(name: str, doc: str) -> int:
    """What ``python -m analysis.<name>`` does for a module that is a section of another tool's
    report: ``--help`` shows its docstring; anything else says where it runs, in one line (exit 2)."""
    import argparse

    ap = argparse.ArgumentParser(prog=f"python -m analysis.{name}", description=doc.split("\n\n")[0])
    ap.epilog = "A section of analysis.reproduce's report, not a tool of its own: python -m analysis.reproduce"
    ap.parse_args()
    print(
        f"analysis.{name}: error: a section of analysis.reproduce's report: run python -m analysis.reproduce "
        f"(--skip leaves sections out)",
        file=sys.stderr,
    )
    return 2


def fmt(x, digits=4) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}g}"


def metrics_of(task: str) -> tuple[str, ...]:
    return tuple(m for m in tasks.get(task).protocol.metrics if m != "time_s")


def dump_json(path: Path, obj) -> None:
    atomic(path, json.dumps(obj, indent=2, default=float) + "\n")


def runs_table(d: dict) -> str:
    """A design's runs per cell as a plan's [runs] table: one line per claim, its changes inline."""
    per: dict[str, dict] = {}
    for cell in d["cells"]:
        per.setdefault(cell["id"], {})[cell["variant"]] = cell["runs"]
    return "\n".join(
        f"{cid} = {{ {', '.join(f'{json.dumps(v)} = {n}' for v, n in vs.items())} }}" for cid, vs in per.items()
    )
