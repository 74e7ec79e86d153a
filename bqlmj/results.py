"""The results folder of a ``train`` run: ``runs.csv`` and ``summary.json``, kept whole.

- One writer per folder: an exclusive ``flock`` on the folder itself, held while the
  run lasts and released by the kernel however the process ends; a second writer gets
  ``FolderBusy``.
- Rows are appended to ``runs.csv`` as runs finish, one ``write`` per row, flushed, and
  fsync'd at most once a second (and at the end): O(1) work per run, and a finished
  run is on disk however the process is stopped. When the run ends (finished or
  stopped), the file is rewritten once, sorted by method and run, atomically.
- Every other write is atomic (a temporary file, fsync, rename); a temporary file is
  removed on any error, and stale ones from a killed process are removed on open.
- ``--resume`` validates every kept row: columns, method, run index, seed, duplicates,
  numbers; ``BadResults`` names the file and line.
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import math
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

if TYPE_CHECKING:
    import pandas as pd

    from bqlmj.tasks.spec import TaskSpec

import numpy as np

FSYNC_EVERY_S = 1.0


class BadResults(ValueError):
    """A results file that cannot be trusted (resume refuses it)."""


class FolderBusy(ValueError):
    """Another process holds the results folder."""


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half a file,
    and no temporary file left behind, whatever goes wrong."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def check_writable(folder: Path) -> None:
    """Create ``folder`` and write, fsync and remove a 4 KiB probe in it: a folder that
    cannot be written, or sits on a full disk, fails here (OSError), before any work."""
    folder.mkdir(parents=True, exist_ok=True)
    probe = folder / f".write-test{os.getpid()}.tmp"
    try:
        with open(probe, "w") as fh:
            fh.write("x" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
    finally:
        probe.unlink(missing_ok=True)


def csv_line(row: dict[str, Any], columns: list[str]) -> str:
    buf = io.StringIO()
    csv.DictWriter(buf, columns, lineterminator="\n").writerow(
        {k: ("" if math.isnan(v) else repr(v)) if isinstance(v, float) else v for k, v in row.items()}
    )
    return buf.getvalue()


def csv_text(rows: list[dict[str, Any]], columns: list[str], labels: dict[str, Any] | None = None) -> str:
    return ",".join(columns) + "\n" + "".join(csv_line({**(labels or {}), **r}, columns) for r in rows)


# Learning curves: one line per learning episode (trial) of every run, in the order runs finish.
CURVES = "curves.csv"
CURVE_HEADER = "method,run,episode,steps\n"


def _curve_key(line: str) -> tuple[str, int | str]:
    method, run, _ = line.split(",", 2)
    return method, int(run) if run.isdigit() else run


# What every row of runs.csv says of its run besides the method (from summary.json), so that
# rows of several folders can be stacked and still say where they came from.
LABELS = ("task", "physics", "preset", "variant")
TEXT_COLUMNS = frozenset(LABELS) | {"method"}


def labels(doc: dict[str, Any]) -> dict[str, Any]:
    """The LABELS of a run described by summary.json's ``doc`` (empty where it has none)."""
    variant = doc.get("variant") or ""
    if isinstance(variant, dict):
        variant = variant.get("name", "")
    return {
        "task": doc.get("task") or "",
        "physics": doc.get("physics") or "",
        "preset": doc.get("preset") or "",
        "variant": variant,
    }


def _number(text: str) -> int | float:
    """A cell's number: an int, a float, or NaN for an empty cell (a metric a run does not have,
    such as the mountain car's TLE with no successful test episode; older files wrote 'nan')."""
    if text == "":
        return math.nan
    try:
        return int(text)
    except ValueError:
        return float(text)


def parse_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of a runs.csv, with the numbers they were written with (no validation)."""
    with open(path) as fh:
        return [{k: (v if k in TEXT_COLUMNS else _number(v)) for k, v in r.items()} for r in csv.DictReader(fh)]


def read_rows(
    path: Path, columns: list[str], methods: dict[str, Any], runs: int, seed: int, labels: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    """The rows of ``path``, each validated; BadResults naming the file and line otherwise.

    ``methods`` maps each method to its position (its configuration's order); the rows' LABELS
    must be ``labels`` and are left out of the rows returned."""
    labels = labels or {}
    if not path.exists():
        return []
    if not path.is_file():
        raise BadResults(f"{path} is not a file")
    text = path.read_text(errors="replace")
    if text and not text.endswith("\n"):
        raise BadResults(f"{path}: the last line is cut off (line {text.count(chr(10)) + 1})")
    lines = text.splitlines()
    if not lines:
        return []
    header = lines[0].split(",")
    if header != columns:
        raise BadResults(f"{path}: line 1: columns {lines[0]!r}, expected {','.join(columns)!r}")
    rows: list[dict[str, Any]] = []
    seen: set[Any] = set()
    for n, line in enumerate(lines[1:], start=2):
        cells = next(csv.reader([line]))
        where = f"{path}: line {n}"
        if len(cells) != len(columns):
            raise BadResults(f"{where}: {len(cells)} fields, expected {len(columns)}")
        row: dict[str, Any] = dict(zip(columns, cells))
        wrong = [k for k, v in labels.items() if row.pop(k) != v]
        if wrong:
            raise BadResults(
                f"{where}: {wrong[0]} {cells[columns.index(wrong[0])]!r} is not this run's {labels[wrong[0]]!r}"
            )
        if row["method"] not in methods:
            raise BadResults(f"{where}: method {row['method']!r} is not one of this run's ({', '.join(methods)})")
        try:
            row.update({k: _number(v) for k, v in row.items() if k not in TEXT_COLUMNS})
        except ValueError:
            raise BadResults(f"{where}: a value is not a number") from None
        if not (isinstance(row["run"], int) and 0 <= row["run"] < runs):
            raise BadResults(f"{where}: run {row['run']!r} is outside 0..{runs - 1}")
        if row["seed"] != seed:
            raise BadResults(f"{where}: seed {row['seed']!r} is not this run's seed {seed}")
        if (row["method"], row["run"]) in seen:
            raise BadResults(f"{where}: {row['method']} run {row['run']} appears twice")
        if any(isinstance(v, float) and math.isinf(v) for v in row.values()):
            raise BadResults(f"{where}: an infinite value")
        seen.add((row["method"], row["run"]))
        rows.append(row)
    return rows


def read_summary(out: Path, who: str | None = None) -> dict[str, Any]:
    """The folder's summary.json; BadResults, its message starting with ``who`` (the caller: by
    default ``--resume OUT``), if it is missing or is not a run's summary."""
    who = who or f"--resume {out}"
    path = out / "summary.json"
    if not path.is_file():
        raise BadResults(f"{who}: no summary.json there" + (" to resume from" if who.startswith("--resume") else ""))
    try:
        doc = json.loads(path.read_text(errors="replace"))
    except json.JSONDecodeError as e:
        raise BadResults(f"{who}: summary.json is not valid JSON ({e.msg})") from None
    if not isinstance(doc, dict):
        raise BadResults(f"{who}: summary.json holds {type(doc).__name__}, not a run's summary")
    if not {"task", "config", "runs", "seed"} <= set(doc):
        raise BadResults(f"{who}: summary.json holds no run's summary (task, config, runs, seed)")
    for name, ok, what in (  # a hand-edited summary: its values' types, named
        ("task", isinstance(doc["task"], str), "a task's name"),
        (
            "config",
            isinstance(doc["config"], dict) and all(isinstance(m, str) for m in doc["config"]),
            "a table of methods",
        ),
        ("runs", type(doc["runs"]) is int and doc["runs"] >= 1, "a whole number of runs >= 1"),
        ("seed", type(doc["seed"]) is int and doc["seed"] >= 0, "a whole number >= 0"),
    ):
        if not ok:
            raise BadResults(f"{who}: summary.json's {name} must be {what}, got {doc[name]!r}")
    return doc


class ResultsFolder:
    """The open results folder of one run: locked, appended to, finished atomically."""

    def __init__(self, out: Path, columns: list[str], order: dict[str, Any], labels: dict[str, Any] | None = None):
        self.out, self.columns, self.order = out, columns, order
        self.labels: dict[str, Any] = labels or {}
        self.rows: list[dict[str, Any]] = []
        self._fd: int | None = None
        self._fh: Any = None  # runs.csv and curves.csv, open for appending while runs finish
        self._curves: Any = None
        self._synced = 0.0

    def lock(self) -> "ResultsFolder":
        """Take the folder for this process (FolderBusy if another holds it); clear stale temporaries."""
        self._fd = os.open(self.out, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            self._fd = None
            raise FolderBusy(
                f"{self.out} is being written by another bqlmj.train; wait for it or choose another --out"
            ) from None
        for stale in self.out.glob(".*.tmp*"):
            stale.unlink(missing_ok=True)
        return self

    def start(self, kept: list[dict[str, Any]]) -> None:
        """Begin runs.csv with the rows kept from an interrupted run, and curves.csv with their
        curves (a curve whose run did not reach runs.csv is dropped)."""
        self.rows = list(kept)
        keep = {(r["method"], r["run"]) for r in kept}
        old = self.out / CURVES
        lines = [CURVE_HEADER]
        if keep and old.is_file():
            with open(old) as fh:
                lines += [line for line in fh if _curve_key(line) in keep]
        atomic_write(old, "".join(lines))
        atomic_write(self.out / "runs.csv", csv_text(self.sorted(), self.columns, self.labels))
        self._fh = open(self.out / "runs.csv", "a")
        self._curves = open(old, "a")

    def append(self, row: dict[str, Any]) -> None:
        """Add a finished run: its curve (``row["curve"]``, if any) to curves.csv, then its row
        to runs.csv, each one write, flushed; a failed write leaves both files as they were."""
        curve = row.pop("curve", None)
        line = csv_line({**self.labels, **row}, self.columns)
        sizes = self._fh.tell(), self._curves.tell()
        try:
            if curve is not None:
                self._curves.write("".join(f"{row['method']},{row['run']},{i},{n}\n" for i, n in enumerate(curve)))
                self._curves.flush()
            self._fh.write(line)
            self._fh.flush()
            if time.monotonic() - self._synced >= FSYNC_EVERY_S:
                os.fsync(self._curves.fileno())
                os.fsync(self._fh.fileno())
                self._synced = time.monotonic()
        except OSError:
            self._truncate(*sizes)
            raise
        self.rows.append(row)

    def _close_file(self) -> None:
        for name in ("_fh", "_curves"):
            if getattr(self, name) is not None:
                try:
                    getattr(self, name).close()
                except OSError:  # a full disk: what was written is on disk already
                    pass
                setattr(self, name, None)

    def _truncate(self, size: int, curves_size: int) -> None:
        self._close_file()
        for name, at in (("runs.csv", size), (CURVES, curves_size)):
            with open(self.out / name, "r+") as fh:
                fh.truncate(at)
        self._fh, self._curves = open(self.out / "runs.csv", "a"), open(self.out / CURVES, "a")

    def sorted(self) -> list[dict[str, Any]]:
        return sorted(self.rows, key=lambda r: (self.order[r["method"]], r["run"]))

    def finish(self) -> None:
        """Rewrite runs.csv sorted, atomically (a full disk keeps the appended file, which is whole)."""
        self._close_file()
        atomic_write(self.out / "runs.csv", csv_text(self.sorted(), self.columns, self.labels))

    def close(self) -> None:
        self._close_file()
        if self._fd is not None:
            os.close(self._fd)  # releases the lock
            self._fd = None


def load(folder: str | os.PathLike[str]) -> pd.DataFrame:
    """A results folder's runs as a pandas DataFrame: runs.csv's columns, the run's task,
    physics, preset and variant (LABELS) first and empty cells NaN. (A folder written before
    the labels were columns takes them from its summary.json.)"""
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("bqlmj.results.load needs pandas: pip install pandas") from None
    folder = Path(folder)
    who = f"bqlmj.results.load({str(folder)!r})"
    doc = read_summary(folder, who)
    path = folder / "runs.csv"
    if not path.is_file() or not path.read_text(errors="replace").strip():
        raise BadResults(f"{who}: runs.csv is missing or empty")
    from bqlmj import tasks

    try:
        spec = tasks.get(doc["task"])  # the folder's task, named in its summary: resolved here
    except ValueError:
        raise BadResults(f"{who}: summary.json names the task {doc['task']!r}, which is not one of bqlmj's") from None
    columns = result_columns(spec)
    head = path.read_text(errors="replace").split("\n", 1)[0].split(",")
    old = head == columns[len(LABELS) :]  # written before the labels were columns: from summary.json
    methods = {m: i for i, m in enumerate(doc["config"])}
    try:  # the rules --resume reads a folder by: a cut line, a foreign row, a bad value are refused
        rows = read_rows(
            path,
            columns[len(LABELS) :] if old else columns,
            methods,
            doc["runs"],
            doc["seed"],
            {} if old else labels(doc),
        )
    except BadResults as e:
        raise BadResults(f"{who}: {e}") from None
    frame = pd.DataFrame(rows, columns=[c for c in columns if c not in LABELS])
    for i, (name, value) in enumerate(labels(doc).items()):
        frame.insert(i, name, value)
    return frame


def load_curves(folder: str | os.PathLike[str]) -> pd.DataFrame:
    """A results folder's learning curves (curves.csv) as a pandas DataFrame: method, run,
    episode (from 0) and its steps, sorted by method, run and episode. Checked against the folder's
    summary.json and runs.csv first: BadResults (one line, naming the file and its first bad line)
    for a cut or malformed file, a method or run the folder has no row of, steps that are not
    whole numbers >= 0, and a run whose episodes are not 0, 1, 2, ... once each (two files mixed)."""
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("bqlmj.results.load_curves needs pandas: pip install pandas") from None
    folder = Path(folder)
    who = f"bqlmj.results.load_curves({str(folder)!r})"
    runs = load(folder)  # the folder's own checks, and the runs the curves must belong to
    path = folder / CURVES
    if not path.is_file():
        raise BadResults(f"{who}: {CURVES} is missing")
    raw = path.read_bytes()
    columns = ["method", "run", "episode", "steps"]
    head = raw.split(b"\n", 1)[0].decode(errors="replace")
    if head.split(",") != columns:
        raise BadResults(f"{path}: line 1: columns {head[:80]!r}, expected {','.join(columns)!r}")
    if not raw.endswith(b"\n"):
        lines = raw.count(b"\n") + 1
        raise BadResults(f"{path}: the last line is cut off (line {lines})")
    widths = [line.count(b",") + 1 for line in raw.split(b"\n")[:-1]]  # no field holds a comma
    wide = next((i for i, n in enumerate(widths) if n != len(columns)), None)
    if wide is not None:
        raise BadResults(f"{path}: line {wide + 1}: {widths[wide]} fields, expected {len(columns)}")
    try:
        frame = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False, encoding="utf-8")  # read once
    except (ValueError, pd.errors.ParserError) as e:  # bytes that are no text
        raise BadResults(f"{path}: {str(e).splitlines()[0]}") from None
    numbers = {c: pd.to_numeric(frame[c], errors="coerce") for c in ("run", "episode", "steps")}
    for c, v in numbers.items():
        bad = v.isna() | (v < 0) | (v != v.round())
        if bad.any():
            i = int(bad.to_numpy().nonzero()[0][0])
            raise BadResults(f"{path}: line {i + 2}: {c} {frame[c].iloc[i]!r} is not a whole number >= 0")
    frame = frame.assign(**{c: v.astype("int64") for c, v in numbers.items()})
    own = set(zip(runs["method"], runs["run"]))
    foreign = ~pd.Series([k in own for k in zip(frame["method"], frame["run"])], dtype=bool)
    if foreign.any():
        i = int(foreign.to_numpy().nonzero()[0][0])
        raise BadResults(
            f"{path}: line {i + 2}: method {frame['method'].iloc[i]!r} run {frame['run'].iloc[i]} "
            "has no row in runs.csv"
        )
    expected = frame.groupby(["method", "run"], sort=False).cumcount()
    out_of_order = frame["episode"].to_numpy() != expected.to_numpy()
    if out_of_order.any():
        i = int(out_of_order.nonzero()[0][0])
        raise BadResults(
            f"{path}: line {i + 2}: episode {frame['episode'].iloc[i]} of {frame['method'].iloc[i]} run "
            f"{frame['run'].iloc[i]}, expected {int(expected.iloc[i])}: a run's episodes are 0, 1, 2, ... once each"
        )
    return frame.sort_values(["method", "run", "episode"], kind="stable", ignore_index=True)


def curve_band(
    curves: Iterable[Sequence[float] | np.ndarray], least: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Learning curves of many runs (each a sequence of episode lengths, of its own length) as
    (episode from 0, mean, 25th, 75th percentile) across the runs still learning at each episode,
    kept while at least ``least`` runs and a tenth of them are: past that, a mean of a few runs
    reads as a trend of them all."""
    curves = [np.asarray(c, dtype=np.float64) for c in curves]
    a = np.full((len(curves), max(len(c) for c in curves)), np.nan)
    for i, c in enumerate(curves):
        a[i, : len(c)] = c
    going = np.isfinite(a).sum(axis=0)
    keep = going >= max(least, 0.1 * len(curves))
    a = a[:, keep]
    lo, hi = np.nanpercentile(a, [25, 75], axis=0)
    return np.flatnonzero(keep), np.nanmean(a, axis=0), lo, hi


def result_columns(spec: TaskSpec) -> list[str]:
    """runs.csv's columns for task ``spec`` (a ``tasks.TaskSpec``)."""
    return [*LABELS, "method", "run", "seed", *spec.protocol.metrics]


def summarize(rows: list[dict[str, Any]], metrics: tuple[str, ...]) -> dict[str, Any]:
    out: dict[str, dict[str, Any]] = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        sel = [r for r in rows if r["method"] == method]
        out[method] = {"runs": len(sel)}
        for m in metrics:
            v = np.array([r[m] for r in sel], dtype=float)
            v = v[np.isfinite(v)]
            out[method][m] = {
                "mean": float(v.mean()) if v.size else None,
                "std": float(v.std(ddof=1)) if v.size > 1 else None,
            }
    return out


def write_summary(
    out: Path, doc: dict[str, Any], rows: list[dict[str, Any]], metrics: tuple[str, ...], partial: bool, wall: float
) -> None:
    full = {
        **doc,
        "partial": partial,
        "finished_runs": len(rows),
        "methods": summarize(rows, metrics),
        "wall_time_s": wall,
    }
    atomic_write(out / "summary.json", json.dumps(full, indent=2) + "\n")


def same_metrics(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal metrics apart from time_s, NaN equal to NaN (a TLE with no successful test)."""
    keys = [k for k in a if k != "time_s"]
    return all(a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in keys)


COMPARED = ("task", "runs", "seed", "physics", "preset", "config", "models")


def resumed_rows(out: Path, doc: dict[str, Any], spec: TaskSpec) -> list[dict[str, Any]]:
    """The finished rows of an interrupted run of task ``spec`` in ``out``, each validated;
    ValueError unless its configuration is ``doc``'s and every row is one of its runs."""
    old = read_summary(out)
    for key in COMPARED:
        if old.get(key) != doc[key]:
            raise ValueError(f"--resume {out}: the configuration differs from the one there ({key})")
    doc["resume_commands"] = old.get("resume_commands", []) + [doc["command"]]
    doc["command"] = old["command"]  # the command whose results these are
    methods = {m: i for i, m in enumerate(doc["config"])}
    return read_rows(out / "runs.csv", result_columns(spec), methods, doc["runs"], doc["seed"], labels(doc))


def open_folder(out: Path, force: bool, resume: bool) -> ResultsFolder:
    """Create (or, with ``resume``, find) the folder and lock it for this process."""
    try:
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {out} is a file, not a folder")
        if resume and not out.is_dir():
            raise ValueError(f"--resume {out}: no summary.json there to resume from")
        out.mkdir(parents=True, exist_ok=True)
        folder = ResultsFolder(out, [], {}).lock()
        check_writable(out)  # a folder on a full disk fails here, not mid-run
    except OSError as e:
        raise ValueError(f"--out {str(out)[:80]} cannot be written: {e.strerror or e}") from None
    if not resume and (out / "runs.csv").exists() and not force:
        folder.close()
        raise ValueError(f"--out {out} already holds results (runs.csv); pass --force to overwrite")
    return folder
