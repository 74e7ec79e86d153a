# bqlmj picks a headless OpenGL (EGL, else OSMesa) when it is imported before MuJoCo and no
# display or MUJOCO_GL is set; some test modules import mujoco first, so it is imported here,
# before any of them (as a user's script imports bqlmj before rendering).
import bqlmj  # noqa: F401

import socket  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture
def free_port():
    """A function giving a TCP port nothing on 127.0.0.1 listens at (at the time of the call)."""

    def pick() -> int:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    return pick
