"""The compiled learning loop: what it reads, what it reports, and how it is built.

The loop itself is ``_loop.py`` (``run_episode``, ``run_phase``): one step loop for
every task, physics, method and protocol. ``build(...)`` specializes it to one
(task step, method, backward) combination by writing a copy of it whose BINDINGS line binds
those functions as globals (line k of the copy is line k of the template), so that numba
compiles direct calls -- as fast as a hand-written loop of that combination -- and caches
the machine code on disk by the copy's path. The copy's name is a hash of everything that
goes into it (the template, the bindings, the sources of the modules the template and the
bindings import, transitively: ``_jit.sources_digest``; numba's version and bounds-checking),
so a change to any of them compiles anew, an edit to any other module (the CLI, the
recorder) compiles nothing, and two processes writing the same kernel write the same bytes.

A kernel is compiled once per machine, then loaded from disk (~0.1 s); the bound
functions must hold no process address (numba cannot cache those: MuJoCo's steps carry
theirs in ``p``). If the cache folder cannot be written, kernels go to a private
temporary folder of the process and are not reused. The folder keeps the
``KEEP_KERNELS`` (256, or $BQLMJ_CACHE_KERNELS) most recently used kernels: the first
kernel a process loads prunes the rest (``prune``), except any used in the last hour.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np

from bqlmj._jit import hot, sources_digest
from bqlmj.methods.backward import Memory, Replay

if TYPE_CHECKING:
    from bqlmj.methods.common import Method
    from bqlmj.tasks.spec import Task

# Columns of a trace row after the state's own columns.
TR_ACTION, TR_REWARD, TR_TEMP, TR_DELTA, TR_INDEX = range(5)
TRACE_EXTRA = 5

# run.status: a numerical fault (code) and the step it happened at.
FAULT, FAULT_STEP = range(2)
FAULT_STATE, FAULT_Q, FAULT_TEMPERATURE, FAULT_STOPPED = 1, 2, 3, 4
FAULTS = {FAULT_STATE: "state or reward", FAULT_Q: "Q-value", FAULT_TEMPERATURE: "temperature"}
# The stop flag the compiled loops poll (every episode start and every 2**16 steps): set by
# the process's main thread to end a run executing in another thread (the loops release
# the GIL) within milliseconds, whatever the episode's length.
STOP = np.zeros(1, np.int64)
POLL_MASK = 0xFFFF

# Stopping rules of a phase.
ALL_EPISODES, UNTIL_TERMINATIONS, UNTIL_SURVIVAL = range(3)


class Run(NamedTuple):
    """Everything one run carries through its phases (the compiled loop reads it). Its
    random generator travels apart, as an argument of its own: a Generator inside this tuple
    would send numba's dispatcher to its slow path, ~0.1 ms on every compiled call."""

    state: np.ndarray  # the task's state, advanced in place
    Q: np.ndarray  # (n_states, n_actions)
    hp: Any  # the method's parameters
    ms: Any  # the method's own state
    M: Memory  # backward Q-learning's record, Eq. (10): at least max_steps rows when it learns
    replay: Replay
    status: np.ndarray  # int64 [fault code, fault step]
    stop: np.ndarray  # STOP


class PhaseSpec(NamedTuple):
    """One learning or test phase: how it acts and when it stops."""

    learn: bool  # the method acts and updates
    explore: bool  # the method's own selection acts (learning, or a Boltzmann test)
    max_steps: int  # cut-off of an episode
    rule: int  # ALL_EPISODES, UNTIL_TERMINATIONS (``target`` of them), UNTIL_SURVIVAL
    target: int
    test_t: float  # the temperature of a test phase that explores


class Phase(NamedTuple):
    """Per-episode results of a phase."""

    steps: np.ndarray
    returns: np.ndarray
    terminated: np.ndarray


@hot
def phase_over(ph: PhaseSpec, count: int, terminated: bool) -> bool:
    """The stopping rule: ``target`` terminated episodes (the cliff's 300 goal arrivals), or
    the first episode that was not terminated (the cart-pole's balanced trial)."""
    if ph.rule == UNTIL_TERMINATIONS:
        return count >= ph.target
    if ph.rule == UNTIL_SURVIVAL:
        return not terminated
    return False


@hot
def finite_state(state: np.ndarray, r: float, dim: int) -> bool:
    """Whether r and state[:dim] are finite."""
    ok = math.isfinite(r)
    for i in range(dim):
        ok = ok and math.isfinite(state[i])
    return ok


@hot
def fault(status: np.ndarray, code: int, n: int) -> None:
    """Record a numerical fault at step n; the episode and its phase stop."""
    status[FAULT] = code
    status[FAULT_STEP] = n


# --- building kernels -------------------------------------------------------------------

TEMPLATE = Path(__file__).with_name("_loop.py")
_LOADED: dict[Any, Any] = {}  # by file name, and by the bindings that made it


def cache_dir() -> Path:
    """Where kernels are written: $BQLMJ_CACHE_DIR, else $XDG_CACHE_HOME/bqlmj (~/.cache/bqlmj),
    else a folder of this user's in the temporary directory."""
    if os.environ.get("BQLMJ_CACHE_DIR"):
        return Path(os.environ["BQLMJ_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bqlmj" / "kernels"


def _where(obj) -> tuple[str, str]:
    """(module, expression) under which ``obj`` can be imported: a global of its module, or an
    entry of the module's declared table ``STEPS`` (the MuJoCo steps, made per process)."""
    fn = getattr(obj, "py_func", obj)
    mod = sys.modules.get(fn.__module__)
    for name, value in vars(mod).items() if mod else ():
        if value is obj:
            return fn.__module__, f"getattr(importlib.import_module({fn.__module__!r}), {name!r})"
    for name, value in getattr(mod, "STEPS", {}).items():
        if value is obj:
            return fn.__module__, f"importlib.import_module({fn.__module__!r}).STEPS[{name!r}]"
    raise ValueError(f"{fn.__qualname__} is not a global of module {fn.__module__}: a kernel cannot bind it")


def build(task: Task, method: Method, backward: bool) -> Any:
    """The loop compiled for one task (a ``tasks.Task``: its step, observe, reset and sense, on
    states of its ``state_dim`` entries), method and backward flag: a module with
    ``run_phase`` and ``run_episode``. Built once per process for the same bindings (every
    run of a sweep asks again)."""
    step, observe, reset, sense, dim = task.step, task.observe, task.reset, task.sense, task.state_dim
    key = (step, observe, reset, sense, method, backward, dim)
    known = _LOADED.get(key)
    if known is not None:
        return known
    binds = {
        "STEP": step,
        "OBSERVE": observe,
        "RESET": reset,
        "SENSE": sense,
        "TEMPERATURE": method.temperature,
        "SELECT": method.select,
        "UPDATE": method.update,
    }
    where = {k: _where(v) for k, v in binds.items()}
    header = ["import importlib", "from bqlmj._jit import kernel_jit"]
    header += [f"{k} = {expr}" for k, (_, expr) in where.items()]
    header += [f"ON_POLICY = {bool(method.on_policy)}", f"BACKWARD = {bool(backward)}", f"DIM = {int(dim)}"]
    header += ["JIT = kernel_jit"]
    lines = TEMPLATE.read_text().split("\n")
    at = next(i for i, line in enumerate(lines) if line.endswith("  # BINDINGS"))  # made here, line for line
    lines[at] = "; ".join(header) + "  # generated by bqlmj.kernel.build from bqlmj/_loop.py; do not edit"
    text = "\n".join(lines)
    files = [TEMPLATE] + sorted({getattr(sys.modules[m], "__file__", None) or m for m, _ in where.values()})
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        raise ValueError(f"a kernel binds {missing[0]!r}, which has no source file to key its cache on")
    digest = hashlib.sha256(
        text.encode() + sources_digest(files) + numba.__version__.encode() + str(numba.config.BOUNDSCHECK).encode()  # type: ignore[attr-defined]
    )
    name = f"k{digest.hexdigest()[:24]}"
    if name not in _LOADED:
        _LOADED[name] = _load(name, text)
    _LOADED[key] = _LOADED[name]
    return _LOADED[name]


def _write(folder: Path, name: str, text: str) -> Path:
    """``folder/name.py`` holding exactly ``text``, written atomically if absent or different."""
    path = folder / f"{name}.py"
    if path.is_file() and path.read_text() == text:
        os.utime(path)  # its last use, for prune()
        return path
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)
    return path


KEEP_KERNELS = 256  # kernels kept in the cache folder (~0.45 MB each), or $BQLMJ_CACHE_KERNELS
PRUNE_GRACE = 3600.0  # seconds: a kernel used this recently is never pruned (another process may be loading it)


def keep_kernels() -> int:
    value = os.environ.get("BQLMJ_CACHE_KERNELS", str(KEEP_KERNELS))
    if not value.isdigit():
        raise ValueError(f"BQLMJ_CACHE_KERNELS must be a whole number of kernels, not {value!r}")
    return int(value)


def prune(folder: Path, keep: int, grace: float = PRUNE_GRACE) -> list[str]:
    """Delete the least recently used kernels of ``folder`` beyond the ``keep`` most recent
    (with their machine code in ``__pycache__``), except any loaded in this process or used
    in the last ``grace`` seconds. Returns the names deleted."""

    def last_use(path):
        try:
            return path.stat().st_mtime
        except FileNotFoundError:  # pruned meanwhile by another process
            return 0.0

    now = time.time()
    gone = []
    for path in sorted(folder.glob("k*.py"), key=last_use, reverse=True)[keep:]:
        if path.stem in _LOADED or now - last_use(path) < grace:
            continue
        for f in [path, *(folder / "__pycache__").glob(f"{path.stem}.*")]:
            f.unlink(missing_ok=True)
        gone.append(path.stem)
    return gone


def _load(name: str, text: str):
    folder = cache_dir()
    try:
        path = _write(folder, name, text)
        if not _LOADED:  # once a process
            prune(folder, keep_kernels())
    except OSError:  # an unwritable cache folder: a private one, for this process only
        path = _write(Path(tempfile.mkdtemp(prefix="bqlmj-kernels-")), name, text)
    spec = importlib.util.spec_from_file_location(f"bqlmj_kernels.{name}", path)
    assert spec is not None and spec.loader is not None  # a .py file always has a spec and a loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
