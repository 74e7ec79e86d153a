# bqlmj picks a headless OpenGL (EGL, else OSMesa) when it is imported before MuJoCo and no
# display or MUJOCO_GL is set; some test modules import mujoco first, so it is imported here,
# before any of them (as a user's script imports bqlmj before rendering).
import bqlmj  # noqa: F401
