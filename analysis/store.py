"""The cells the analysis scripts need, run once, in parallel, and kept.

A *cell* is (task, method, physics, overrides, runs): one configuration of the paper's
experiments. Scripts name the cells they need (``cells(ctx)``); ``Store.ensure`` runs every
missing (cell, run) on the session's executor (local processes or Ray), keeps the rows with
their learning curves, and ``Store.rows(cell)`` hands them out. Runs use the seed and run
index alone, so a cell asked for by several scripts is run once, and the same seeds pair runs
across methods (the mountain car's starts are shared by all of them). A store may keep a
journal (one JSON line per finished run) and its compact, committed copy (``runs.jsonl.gz``).
"""

from __future__ import annotations

import gzip
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bqlmj import tasks
from bqlmj.config import DEFAULT_PRESET, default_config
from bqlmj.executor import Executor


PAPER_RUNS = {"cliffwalk": 100, "mountaincar": 100, "cartpole": 50}


QUICK_RUNS = {"cliffwalk": 4, "mountaincar": 3, "cartpole": 3}


QUICK_BUDGET = {
    "cliffwalk": {},
    "mountaincar": {"episodes": 40, "test_episodes": 10},
    "cartpole": {"episodes": 60, "max_steps": 3000},
}


class Key(NamedTuple):
    """A cell without its run count: where its runs are kept (run k depends on the seed and k
    alone, not on how many runs the cell has)."""

    task: str
    method: str
    physics: str
    overrides: tuple  # sorted (name, value) pairs for default_config: preset, variant, budget, settings


class Cell(NamedTuple):
    """One configuration of the paper's experiments and how many runs of it are asked for. It
    dumps to JSON as the list it was before it had names; ``repr(tuple(cell))`` is its old text."""

    task: str
    method: str
    physics: str
    overrides: tuple
    runs: int

    @property
    def key(self) -> Key:
        return Key(*self[:4])


@dataclass
class Context:
    physics: str = "equations"
    quick: bool = False
    workers: int = os.cpu_count() or 1
    out: Path = Path("reproduction")
    seed: int = 0
    executor: str = "local"
    ray_address: str | None = None
    runs_fraction: float = 1.0  # of the paper's run counts
    task_runs: tuple = ()  # (task, runs) pairs that override runs_fraction for those tasks
    preset: str = DEFAULT_PRESET  # the open choices' values (bqlmj/presets/), unless a cell overrides it
    variant: str = ""  # a physics variant (bqlmj.variants) for every task that has one of that name

    def runs(self, task: str) -> int:
        if self.quick:
            return QUICK_RUNS[task]
        return dict(self.task_runs).get(task) or max(3, int(round(PAPER_RUNS[task] * self.runs_fraction)))

    def cell(self, task: str, method: str, runs: int | None = None, **overrides) -> Cell:
        budget = QUICK_BUDGET[task] if self.quick else {}
        physics = self.physics if has_physics(task) else "equations"
        variant = {"variant": self.variant} if self.variant in tasks.get(task).physics.variants else {}
        return Cell(
            task,
            method,
            physics,
            tuple(sorted({**budget, "preset": self.preset, **variant, **overrides}.items())),
            runs if runs is not None else self.runs(task),
        )


def has_physics(task: str) -> bool:
    """Whether the physics of ``task`` can change: it has a MuJoCo model (the cliff walk has none,
    and runs under the equations only)."""
    return tasks.get(task).physics.mujoco is not None


COMPACT_S = 300.0  # s between rewrites of the compact journal while runs are made


def compact_path(journal: Path) -> Path:
    """The compact journal beside a working one: runs.jsonl -> runs.jsonl.gz."""
    return journal.with_name(journal.name + ".gz")


@dataclass
class Store:
    ctx: Context
    results: dict = field(default_factory=dict)  # (cell without its run count, run) -> row: see ``key``
    wall: float = 0.0  # seconds spent running
    executor: Executor | None = None  # the session's, set by its owner: workers compile once
    journal: Path | None = None  # every finished run is appended here (one JSON line)
    resumed: int = 0  # runs taken from the journal of an earlier session
    curves: bool = True  # rows keep their learning curves (the confirmatory run reads none)
    compact: bool = False  # also keep the compact journal, journal + ".gz" (``write_compact``)
    borrowed: set = field(default_factory=set)  # keys of runs read from another session's journal (``borrow``)

    def load(self) -> int:
        """Take the finished runs of an earlier session from its journals, the compact one (a
        fresh clone has only it) and then the working one; returns how many."""
        if self.journal is None:
            return 0
        texts = []
        if compact_path(self.journal).exists():
            try:
                texts.append(gzip.decompress(compact_path(self.journal).read_bytes()).decode())
            except (OSError, EOFError, UnicodeDecodeError):
                raise ValueError(f"{compact_path(self.journal)} is not a whole gzip journal: it is damaged") from None
        if self.journal.exists():
            texts.append(self.journal.read_text())
        lines = [line for text in texts for line in text.splitlines() if line.strip()]
        for i, line in enumerate(lines):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                if i == len(lines) - 1:  # the last line, cut by an interruption
                    continue
                raise ValueError(f"{self.journal}: line {i + 1} is not JSON: the journal is damaged") from None
            try:
                row = dict(entry["row"])
                self.results[key(_cell(entry["cell"]), entry["run"])] = row
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{self.journal}: line {i + 1} is not a run's entry (cell, run, row)") from None
            if "seed" in row and row["seed"] != self.ctx.seed:
                raise ValueError(
                    f"{self.journal}: line {i + 1} is a run of seed {row['seed']}, not this session's "
                    f"{self.ctx.seed}: another plan's runs"
                )
        return len(self.results)

    @classmethod
    def read_only(cls, ctx: Context, folder: Path) -> "Store":
        """The finished runs of ``folder``'s journals (the compact one and any working one), in a
        store that writes no journal: another session's results, read and never touched."""
        store = cls(ctx, journal=folder / "runs.jsonl")
        store.load()
        store.journal = None
        return store

    def borrow(self, other: "Store") -> int:
        """Take the runs of another session's store that this one lacks, to read: they are never
        written into this store's journals (that session owns them). Returns how many."""
        new = [k for k in other.results if k not in self.results]
        self.results.update((k, other.results[k]) for k in new)
        self.borrowed.update(new)
        return len(new)

    def write_compact(self) -> None:
        """Every run of the store, one JSON line each in a fixed order, gzip-compressed (no time
        stamp in the header: the same runs give the same bytes), written atomically: what a
        long session commits so that a fresh clone can resume it."""
        if self.journal is None or not self.compact:
            return
        entries = (
            {"cell": c, "run": k, "row": r} for (c, k), r in self.results.items() if (c, k) not in self.borrowed
        )  # cells without their run counts
        lines = sorted(json.dumps(e, sort_keys=True) for e in entries)
        data = gzip.compress(("\n".join(lines) + "\n").encode(), mtime=0)
        path = compact_path(self.journal)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def ensure(self, cells, label="runs"):
        """Run every (cell, run) not yet in the store, in parallel; rows come back tagged."""
        from tqdm import tqdm

        jobs, keys, queued = [], [], set()
        for cell in dict.fromkeys(cells):
            task, method, physics, overrides, runs = cell
            cfg = default_config(task, method, physics=physics, **dict(overrides))
            for k in range(runs):
                if (
                    key(cell, k) not in self.results and key(cell, k) not in queued
                ):  # one cell asked at two counts: once
                    queued.add(key(cell, k))
                    jobs.append((cfg, k, self.ctx.seed, self.curves, len(keys)))
                    keys.append((cell, k))
        if not jobs:
            return
        t0 = last = time.perf_counter()
        journal = open(self.journal, "a") if self.journal else None
        try:
            with tqdm(total=len(jobs), desc=label, unit="run", file=sys.stderr) as bar:
                for row in self.executor.imap(jobs):
                    cell, k = keys[row.pop("tag")]
                    self.results[key(cell, k)] = row
                    if journal:  # one write per line: an interruption cuts at most the last line
                        journal.write(json.dumps({"cell": cell, "run": k, "row": row}) + "\n")
                        journal.flush()
                    bar.update()
                    if self.compact and time.perf_counter() - last > COMPACT_S:
                        self.write_compact()
                        last = time.perf_counter()
        finally:  # an interruption too leaves the compact journal of every finished run
            if journal:
                journal.close()
            self.write_compact()
            self.wall += time.perf_counter() - t0

    def drawn(self, cell) -> int:
        """How many consecutive runs 0, 1, ... of ``cell`` the store holds."""
        n = 0
        while key(cell, n) in self.results:
            n += 1
        return n

    def rows(self, cell) -> list[dict]:
        return [self.results[key(cell, k)] for k in range(cell.runs)]

    def metric(self, cell, name) -> np.ndarray:
        return np.array([r[name] for r in self.rows(cell)], dtype=float)


def key(cell: Cell | Key, k: int) -> tuple[Key, int]:
    """Where run k of a cell is kept: run k depends on the seed and k alone, not on how many
    runs the cell has, so a cell asked for with more runs reuses the ones it has."""
    return Key(*cell[:4]), k


def _cell(obj) -> Cell:
    """A cell read back from JSON (with its run count, or without it: a compact journal's): lists
    become the tuples it was made of."""
    task, method, physics, overrides, *runs = obj
    return Cell(task, method, physics, tuple(tuple(kv) for kv in overrides), (runs[0] if runs else 0))
