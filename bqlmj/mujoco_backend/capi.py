"""MuJoCo's C side as bqlmj calls it from compiled code: libmujoco's functions by address, the
model's and the data's addresses carried at run time, the timer callback turned off, and MuJoCo's
warnings collected instead of printed."""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Any

import mujoco
import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_LIB = ctypes.CDLL(sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))[0])
# The model's and the data's addresses are carried in ``p`` at run time (``MjStep.ptr``), as are the
# C functions' (``Plan.calls``): compiled code that holds no address of this process can be cached.
MODEL, DATA = range(2)


# The Python bindings set MuJoCo's timer callback (mjcb_time) to a clock when mujoco is imported;
# every stage then reads the clock twice (TM_START, TM_END) to fill data.timer for a profiler:
# ~20 clock_gettime calls and ~11% of a cart-pole step on this machine kind (perf). bqlmj reads no
# timer, so a MuJoCo backend turns the callback off (``timer_off``): data.timer stays 0.
_TIMER = ctypes.c_void_p.in_dll(_LIB, "mjcb_time")


def timer_off() -> None:
    """No clock in MuJoCo's steps (``mujoco.set_mjcb_time(None)`` puts the bindings' clock back)."""
    _TIMER.value = None


def addresses(names) -> dict[str, Any]:
    """The addresses of libmujoco's functions ``void f(const mjModel*, mjData*)`` named ``names``."""
    return {name: ctypes.cast(getattr(_LIB, name), ctypes.c_void_p).value for name in names}


if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]  # plain Python: through ctypes

    def _call(fn, model, data):
        """Call the C function ``void fn(const mjModel*, mjData*)`` at address ``fn``."""
        ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t)(int(fn))(int(model), int(data))
else:

    @intrinsic
    def _call(typingctx, fn, model, data):
        """Call the C function ``void fn(const mjModel*, mjData*)`` at address ``fn``."""

        def codegen(context, builder, signature, args):
            fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
            builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])
            return context.get_dummy_value()

        return types.void(fn, model, data), codegen


_WARNINGS: list[str] = []
mujoco.set_mju_user_warning(_WARNINGS.append)  # instead of stderr and MUJOCO_LOG.TXT


class MuJoCoWarning(RuntimeError):
    """MuJoCo reported a warning (bad qpos/qvel/qacc, after which it resets the state)."""
