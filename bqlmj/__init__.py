"""bqlmj: Backward Q-learning (Wang, Li & Lin 2013) on exact equations and MuJoCo physics.

``import bqlmj`` registers the paper's tasks with Gymnasium:
``bqlmj/CartPole-v0`` (Example 3), ``bqlmj/MountainCar-v0`` (Example 2) and
``bqlmj/CliffWalk-v0`` (Example 1).
"""

import os
import sys


def _die_with_the_pool_parent() -> None:
    """In a worker of bqlmj's own process pool (``BQLMJ_POOL_PARENT``, which the executor sets to
    its pid only while it starts the pool), ask the kernel for SIGKILL when that parent dies
    (``PR_SET_PDEATHSIG``), at the worker's first import: a ``kill -9`` of train then ends its
    workers at once, even while they are still importing (seconds under load, before the pool's
    initializer could set it). Linux only; nothing in any other process."""
    parent = os.environ.get("BQLMJ_POOL_PARENT")
    if not parent or not sys.platform.startswith("linux") or str(os.getpid()) == parent:
        return
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:  # the parent died before the request took effect
        os._exit(1)


_die_with_the_pool_parent()

import gymnasium  # noqa: E402 (after the worker's death signal: the first heavy import)

__version__ = "0.1.0"


def _headless_gl() -> None:
    """With no display and no ``MUJOCO_GL``, pick EGL (or OSMesa) before MuJoCo loads, so that
    ``render_mode="rgb_array"`` works headless instead of failing on GLFW (and aborting the
    next env). Left alone when the user chose, a display exists, or MuJoCo is loaded already."""
    if (
        os.environ.get("MUJOCO_GL")
        or not sys.platform.startswith("linux")
        or os.environ.get("DISPLAY")
        or os.environ.get("WAYLAND_DISPLAY")
        or "mujoco" in sys.modules
    ):
        return
    from ctypes.util import find_library

    for lib, backend in (("EGL", "egl"), ("OSMesa", "osmesa")):
        if find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            return


_headless_gl()

# Gymnasium's passive env checker is off (disable_env_checker=True): on Gymnasium 1.x a rejected
# first reset (a bad options["state"]) leaves it unarmed, and every later first step then
# raises TypeError. The envs pass gymnasium.utils.env_checker.check_env in bqlmj's tests;
# gym.make(..., disable_env_checker=False) turns the checker back on.
# reward_threshold: the cart-pole's return is 0 only for a trial that never fails (balanced to
# the time limit). The mountain car and the cliff walk start anywhere, so no one return
# means solved; they have none.
gymnasium.register(
    "bqlmj/CartPole-v0",
    entry_point="bqlmj.tasks.cartpole:CartPoleEnv",
    vector_entry_point="bqlmj.tasks.vector:CartPoleVectorEnv",
    max_episode_steps=120_000,
    reward_threshold=0.0,
    disable_env_checker=True,
)
gymnasium.register(
    "bqlmj/MountainCar-v0",
    entry_point="bqlmj.tasks.mountaincar:MountainCarEnv",
    vector_entry_point="bqlmj.tasks.vector:MountainCarVectorEnv",
    max_episode_steps=2500,
    disable_env_checker=True,
)
gymnasium.register("bqlmj/CliffWalk-v0", entry_point="bqlmj.tasks.cliffwalk:CliffWalkEnv", disable_env_checker=True)
