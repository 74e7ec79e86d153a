"""The two ways bqlmj compiles code with numba.

``hot`` is for the per-step functions (dynamics, discretizers, action selection,
updates). They never allocate, so they are compiled without numba's reference-counted
runtime (``_nrt=False``): numba otherwise increfs and decrefs every array argument on
each call, and on this machine kind that costs ~40 ns per call against ~5 ns for the
same function without it (measured: a two-comparison function of two arrays called
1e7 times). ``loop`` is for the functions that allocate or are called from Python.
Both cache their machine code on disk (``cache=True``).
"""

from numba import njit


def hot(fn):
    return njit(cache=True, _nrt=False)(fn)


def loop(fn):
    return njit(cache=True)(fn)
