"""The disk cache of compiled code: keyed on what a kernel is made of, pruned, self-healing."""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bqlmj import kernel
from bqlmj._jit import ROOT, closure
from tests.cli import train_ok


def test_a_method_and_its_imports_are_its_closure_and_the_cli_is_not():
    names = {str(p.relative_to(ROOT)) for p in closure([ROOT / "methods" / "q.py"])}
    assert {"methods/q.py", "methods/common.py", "_jit.py"} <= names
    made_of = {str(p.relative_to(ROOT)) for p in closure([kernel.TEMPLATE, ROOT / "tasks" / "cliffwalk.py"])}
    assert {"_loop.py", "kernel.py", "methods/backward.py", "tasks/cliffwalk.py"} <= made_of
    # not even the imports for types only (``if TYPE_CHECKING:``: a task's protocol takes a Config)
    assert not made_of & {"train.py", "sweep.py", "record/__init__.py", "record/recorder.py", "results.py", "cli.py"}
    assert not made_of & {"config.py", "executor.py"}
    assert not made_of & {"learner.py"}


def _compiled(folders):
    """Every machine-code file under ``folders`` with its modification time."""
    return {str(p): p.stat().st_mtime_ns for f in folders for p in Path(f).rglob("*.nbc")}


@pytest.mark.slow
def test_an_edit_to_train_compiles_nothing_and_an_edit_to_a_dependency_compiles_anew(tmp_path):
    """A copy of the package, trained on three times: as it is, after a comment added to
    train.py (every kernel and function loads from disk), and after one added to
    methods/common.py, which q's update inlines (its kernel and q's functions compile anew;
    numba's own key, the source of q.py alone, would have loaded them stale)."""
    shutil.copytree(ROOT, tmp_path / "bqlmj", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "kernels"
    env = dict(os.environ, PYTHONPATH=str(tmp_path), BQLMJ_CACHE_DIR=str(cache))
    args = ["cliffwalk", "--method", "q", "--runs", "1", "--episodes", "20", "--workers", "1", "--no-record"]

    def train(n):
        train_ok(*args, "--out", str(tmp_path / f"r{n}"), env=env, cwd=tmp_path)
        return _compiled([cache, tmp_path / "bqlmj"]), {p.name for p in cache.glob("k*.py")}

    first, kernels = train(0)
    assert len(kernels) == 1 and any("methods" in f for f in first)
    with open(tmp_path / "bqlmj" / "train.py", "a") as f:
        f.write("\n# a comment\n")
    time.sleep(0.01)
    assert train(1) == (first, kernels)  # loaded: no file compiled or added
    with open(tmp_path / "bqlmj" / "methods" / "common.py", "a") as f:
        f.write("\n# a comment\n")
    again, kernels2 = train(2)
    assert len(kernels2 - kernels) == 1
    q = [f for f in first if "/methods/__pycache__/q." in f]
    assert q and all(again[f] != first[f] for f in q)


def _kernel_files(folder, names, ages):
    (folder / "__pycache__").mkdir(parents=True)
    now = time.time()
    for name, age in zip(names, ages):
        for f in (
            folder / f"{name}.py",
            folder / "__pycache__" / f"{name}.run_phase-1.py311.nbi",
            folder / "__pycache__" / f"{name}.run_phase-1.py311.1.nbc",
        ):
            f.write_text("x")
            os.utime(f, (now - age, now - age))


def test_pruning_keeps_the_most_recent_and_never_one_in_use(tmp_path, monkeypatch):
    names = [f"k{i:024d}" for i in range(6)]
    _kernel_files(tmp_path, names, [10_000 * (i + 1) for i in range(6)])  # k0 the most recent
    monkeypatch.setattr(kernel, "_LOADED", {names[5]: object()})  # the oldest, but loaded in this process
    assert kernel.prune(tmp_path, keep=2) == names[2:5]
    left = sorted(p.name.split(".")[0] for p in tmp_path.rglob("k*"))
    assert left == sorted([names[0]] * 3 + [names[1]] * 3 + [names[5]] * 3)
    # used within the grace period: kept even beyond the cap
    _kernel_files(tmp_path / "b", names[:3], [5, 6, 7])
    assert kernel.prune(tmp_path / "b", keep=1) == []
    assert kernel.prune(tmp_path / "b", keep=1, grace=0) == names[1:3]


def test_the_cap_is_read_from_the_environment(monkeypatch):
    monkeypatch.setenv("BQLMJ_CACHE_KERNELS", "12")
    assert kernel.keep_kernels() == 12
    monkeypatch.setenv("BQLMJ_CACHE_KERNELS", "lots")
    with pytest.raises(ValueError, match="BQLMJ_CACHE_KERNELS must be a whole number"):
        kernel.keep_kernels()


HOT = """
import sys
sys.path.insert(0, sys.argv[1])
from hotmod import f
print(f(2.0))
"""


@pytest.mark.slow
def test_a_truncated_machine_code_file_compiles_anew(tmp_path):
    """A kill -9 or a full disk can leave a cache file cut short: numba's own cache then
    raises from pickle on every later load; ours compiles anew and rewrites it."""
    (tmp_path / "hotmod.py").write_text("from bqlmj._jit import hot\n\n@hot\ndef f(x):\n    return x + 1.0\n")

    def run():
        return subprocess.run([sys.executable, "-c", HOT, str(tmp_path)], capture_output=True, text=True, timeout=300)

    assert run().stdout.strip() == "3.0"
    [nbc] = (tmp_path / "__pycache__").glob("*.nbc")
    nbc.write_bytes(nbc.read_bytes()[:40])
    out = run()
    assert out.returncode == 0 and out.stdout.strip() == "3.0", out.stderr[-1500:]
    assert len(nbc.read_bytes()) > 40  # rewritten
    [nbi] = (tmp_path / "__pycache__").glob("*.nbi")
    nbi.write_bytes(nbi.read_bytes()[:10])
    out = run()
    assert out.returncode == 0 and out.stdout.strip() == "3.0", out.stderr[-1500:]


PROBE = """
import json, linecache, sys, traceback
import numpy as np
from bqlmj._jit import hot
from bqlmj.config import default_config
from bqlmj import methods
from bqlmj.methods import q
from bqlmj import tasks
from bqlmj.learner import Learner


@hot
def broken_update(hp, Q, s, a, r, s2, a2, terminal, t, ms):
    return 1.0 / 0.0 if s >= 0 else 0.0


methods.register(q.METHOD.__class__(**{**vars(q.METHOD), "name": "broken", "update": broken_update}))
learner = Learner(default_config("cliffwalk", "broken"), tasks.make("cliffwalk"), np.random.default_rng(0))
try:
    learner.phase("learn", 1)
except ZeroDivisionError as e:
    frames = [(f.filename, f.lineno, linecache.getline(f.filename, f.lineno).strip())
              for f in traceback.extract_tb(e.__traceback__)]
    print(json.dumps(frames))
"""


def test_a_kernels_traceback_names_the_templates_lines(tmp_path):
    """Run as plain Python (NUMBA_DISABLE_JIT), a fault inside the loop is reported at a line
    of the kernel's cached copy; that line's number is the template's line of the same text
    (before, a header of 13 lines shifted every line)."""
    import json

    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", BQLMJ_CACHE_DIR=str(tmp_path / "k"))
    p = subprocess.run([sys.executable, str(probe)], env=env, text=True, capture_output=True, timeout=300)
    assert p.returncode == 0, p.stderr
    frames = [f for f in json.loads(p.stdout) if f[0].startswith(str(tmp_path / "k"))]
    template = kernel.TEMPLATE.read_text().split("\n")
    assert len(frames) >= 2
    for _, line, text in frames:
        assert text and template[line - 1].strip() == text
    assert any("UPDATE(" in text for _, _, text in frames)
