"""How bqlmj compiles code with numba, and what its disk cache is keyed on.

``hot`` is for the per-step functions (dynamics, discretizers, action selection,
updates). They never allocate, so they are compiled without numba's reference-counted
runtime (``_nrt=False``): numba otherwise increfs and decrefs every array argument on
each call, and on this machine kind that costs ~40 ns per call against ~5 ns for the
same function without it (measured: a two-comparison function of two arrays called
1e7 times).

They cache their machine code on disk, keyed on what they are made of. numba's own key
is the source of the function's file alone, yet a compiled function carries inlined
copies of the jitted functions it calls from other modules, so an edit to
``methods/common.py`` would leave ``methods/q.py``'s cached update stale. ``cached``
keys a function instead on ``sources_digest`` of its file: that file and every bqlmj
module it imports, transitively (``imports``). The learning loop's kernels
(``kernel.build``) are named by the same digest. An edit to a module that no compiled
function depends on (the CLI, the recorder, the results, analysis) recompiles nothing.

The learning loop that calls them (``_loop.py``) is compiled per (task step, method,
backward) by ``kernel.build``, with the functions bound as globals rather than passed as
arguments: numba's cache keys a function argument on its object's identity in the
process, so a loop taking its step as an argument can never be loaded from disk again.
The kernels release the GIL (``nogil``), so a run executing in a thread leaves the main
thread free to take Ctrl-C and set the stop flag the loops poll (``kernel.STOP``).
"""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path
from typing import Iterator

from numba import njit
from numba.core.caching import CompileResultCacheImpl, FunctionCache, InTreeCacheLocator, UserWideCacheLocator

ROOT = Path(__file__).resolve().parent  # the bqlmj package


def module_file(name: str) -> Path | None:
    """The source file of bqlmj module ``name`` (``bqlmj.tasks`` -> tasks/__init__.py), or None."""
    parts = name.split(".")
    if parts[0] != "bqlmj":
        return None
    base = ROOT.joinpath(*parts[1:])
    for path in (base / "__init__.py", base.with_suffix(".py")):
        if path.is_file():
            return path
    return None


def _type_checking(node: ast.AST) -> bool:
    """Whether ``node`` is ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``): imports for types
    only, which no compiled code runs."""
    test = getattr(node, "test", None) if isinstance(node, ast.If) else None
    return (
        isinstance(test, ast.Name)
        and test.id == "TYPE_CHECKING"
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _statements(node: ast.AST) -> Iterator[ast.AST]:
    """Every statement under ``node``, nested ones too, but not the body of ``if TYPE_CHECKING:``
    (imports are statements: no expression is visited, a tenth of ast.walk's nodes)."""
    for field in ("body", "orelse", "finalbody", "handlers", "cases"):
        if field == "body" and _type_checking(node):
            continue
        for child in getattr(node, field, None) or ():
            yield child
            yield from _statements(child)


@functools.cache
def imports(path: Path) -> frozenset[Path]:
    """The bqlmj source files that the module at ``path`` imports anywhere in its text
    (``import bqlmj.x``, ``from bqlmj.x import y``, relative imports; y when it is a module)."""
    path = Path(path).resolve()
    tree = ast.parse(path.read_bytes(), str(path))
    package = None  # the package a relative import starts from
    if path.is_relative_to(ROOT):
        package = ".".join(("bqlmj",) + path.relative_to(ROOT).parts[:-1])
    names = []
    for node in _statements(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                if package is None:
                    continue
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names]
            names += subs if all(map(module_file, subs)) else [base] + subs
    return frozenset(f for f in map(module_file, names) if f is not None and f != path)


def closure(paths) -> list[Path]:
    """``paths`` and every bqlmj module they import, transitively, sorted."""
    seen: set[Path] = set()
    todo = [Path(p).resolve() for p in paths]
    while todo:
        p = todo.pop()
        if p not in seen:
            seen.add(p)
            todo += imports(p)
    return sorted(seen)


@functools.cache
def _file_digest(path: Path) -> bytes:
    """sha256 of one source under its name (read once per process: sources do not change under it)."""
    name = str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path.name)
    return hashlib.sha256(name.encode() + b"\0" + path.read_bytes() + b"\0").digest()


def sources_digest(paths) -> bytes:
    """sha256 of the sources of ``closure(paths)``, each under its name."""
    return _closure_digest(tuple(Path(p).resolve() for p in paths))


@functools.cache
def _closure_digest(paths: tuple) -> bytes:
    return hashlib.sha256(b"".join(_file_digest(p) for p in closure(paths))).digest()


class _ByDependencies:
    def get_source_stamp(self):
        return sources_digest([self._py_file])


class _InTree(_ByDependencies, InTreeCacheLocator):
    pass


class _UserWide(_ByDependencies, UserWideCacheLocator):
    pass


class _Impl(CompileResultCacheImpl):
    _locator_classes = [_InTree, _UserWide]


class DependencyCache(FunctionCache):
    """numba's per-function disk cache, stamped with ``sources_digest`` of the function's file."""

    _impl_class = _Impl

    def load_overload(self, sig, target_context):
        try:
            return super().load_overload(sig, target_context)
        except Exception:  # a truncated or corrupt cache file (a full disk, a kill -9): compile anew
            return None

    def save_overload(self, sig, data):
        try:
            super().save_overload(sig, data)
        except Exception:  # an unreadable index (see load_overload): start it again, then save
            self._cache_file.flush()
            super().save_overload(sig, data)


class _Deferred:
    """A ``DependencyCache`` made when the dispatcher first uses it (to load or save machine code),
    not when its module is imported: making one digests the function's sources and finds its
    folder, ~6 ms, and a process imports ~90 such functions but calls a few."""

    def __init__(self, py_func):
        self._py_func, self._made = py_func, None

    def __getattr__(self, name):
        if self._made is None:
            self._made = DependencyCache(self._py_func)
        return getattr(self._made, name)


def cached(dispatcher):
    """``dispatcher`` (a numba function) with its disk cache keyed on its dependencies."""
    if hasattr(dispatcher, "py_func"):  # not under NUMBA_DISABLE_JIT, where it is the function itself
        dispatcher._cache = _Deferred(dispatcher.py_func)
    return dispatcher


def hot(fn):
    return cached(njit(_nrt=False)(fn))


def kernel_jit(fn):
    """How ``kernel.build`` compiles the loop: releasing the GIL, cached like ``hot``."""
    return cached(njit(nogil=True)(fn))
