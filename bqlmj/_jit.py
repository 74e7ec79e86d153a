"""How bqlmj compiles code with numba.

``hot`` is for the per-step functions (dynamics, discretizers, action selection,
updates). They never allocate, so they are compiled without numba's reference-counted
runtime (``_nrt=False``): numba otherwise increfs and decrefs every array argument on
each call, and on this machine kind that costs ~40 ns per call against ~5 ns for the
same function without it (measured: a two-comparison function of two arrays called
1e7 times). They cache their machine code on disk (``cache=True``).

The learning loop that calls them (``_kernel.py``) is compiled per (task step, method,
backward) by ``loop.kernel``, with the functions bound as globals rather than passed as
arguments: numba's cache keys a function argument on its object's identity in the
process, so a loop taking its step as an argument can never be loaded from disk again.
The kernels release the GIL (``nogil``), so a run executing in a thread leaves the main
thread free to take Ctrl-C and set the stop flag the loops poll (``loop.STOP``).
"""

from numba import njit


def hot(fn):
    return njit(cache=True, _nrt=False)(fn)
