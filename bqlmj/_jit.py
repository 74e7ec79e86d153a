"""The two ways bqlmj compiles code with numba.

``hot`` is for the per-step functions (dynamics, discretizers, action selection,
updates). They never allocate, so they are compiled without numba's reference-counted
runtime (``_nrt=False``): numba otherwise increfs and decrefs every array argument on
each call, and on this machine kind that costs ~40 ns per call against ~5 ns for the
same function without it (measured: a two-comparison function of two arrays called
1e7 times). They cache their machine code on disk (``cache=True``).

``loop`` is for the loops that take the task's step, observe and reset functions as
arguments. They are compiled once per process and not cached: numba's cache index
keys on the argument types, which include those functions, and an index holding a
function of another process (a test's toy MDP, a MuJoCo step bound to a model) fails
to save ("underlying object has vanished"). They release the GIL (``nogil``), so a run
executing in a thread leaves the main thread free to take Ctrl-C and set the stop
flag the loops poll (``loop.STOP``).
"""

from numba import njit


def hot(fn):
    return njit(cache=True, _nrt=False)(fn)


def loop(fn):
    return njit(nogil=True)(fn)
