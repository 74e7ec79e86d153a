"""bqlmj: Backward Q-learning (Wang, Li & Lin 2013) on exact equations and MuJoCo physics.

``import bqlmj`` registers the paper's tasks with Gymnasium:
``bqlmj/CartPole-v0`` (Example 3), ``bqlmj/MountainCar-v0`` (Example 2) and
``bqlmj/CliffWalk-v0`` (Example 1).
"""

import os
import sys

import gymnasium

__version__ = "0.1.0"


def _headless_gl() -> None:
    """With no display and no ``MUJOCO_GL``, pick EGL (or OSMesa) before MuJoCo loads, so that
    ``render_mode="rgb_array"`` works headless instead of failing on GLFW (and aborting the
    next env). Left alone when the user chose, a display exists, or MuJoCo is loaded already."""
    if (os.environ.get("MUJOCO_GL") or not sys.platform.startswith("linux") or os.environ.get("DISPLAY")
            or os.environ.get("WAYLAND_DISPLAY") or "mujoco" in sys.modules):
        return
    from ctypes.util import find_library

    for lib, backend in (("EGL", "egl"), ("OSMesa", "osmesa")):
        if find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            return


_headless_gl()

gymnasium.register("bqlmj/CartPole-v0", entry_point="bqlmj.tasks.cartpole:CartPoleEnv",
                   vector_entry_point="bqlmj.tasks.vector:CartPoleVectorEnv", max_episode_steps=120_000)
gymnasium.register("bqlmj/MountainCar-v0", entry_point="bqlmj.tasks.mountaincar:MountainCarEnv",
                   vector_entry_point="bqlmj.tasks.vector:MountainCarVectorEnv", max_episode_steps=2500)
gymnasium.register("bqlmj/CliffWalk-v0", entry_point="bqlmj.tasks.cliffwalk:CliffWalkEnv")
