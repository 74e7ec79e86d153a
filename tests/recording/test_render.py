"""Frames drawn from the state: rgb_array from MuJoCo's renderer (headless, MUJOCO_GL=egl) and numpy."""

import os

import gymnasium as gym
import numpy as np
import pytest

import bqlmj  # noqa: F401


def renderable():
    try:
        import mujoco

        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()
        return True
    except Exception:  # noqa: BLE001 -- no OpenGL here: said in the skip reason
        return False


needs_gl = pytest.mark.skipif(not renderable(), reason=f"no OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')})")


def frame(env_id, state, **kw):
    env = gym.make(env_id, render_mode="rgb_array", **kw)
    env.reset(options={"state": state})
    img = env.render()
    env.close()
    return img


def pole_angle(img):
    """The angle from vertical of the orange pole's pixels (principal axis), positive toward +x (right)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    ys, xs = np.nonzero((r > 150) & (g > 90) & (g < 170) & (b < 90))
    assert xs.size > 50, "no pole in the frame"
    pts = np.c_[xs - xs.mean(), ys - ys.mean()]
    _, _, vt = np.linalg.svd(pts, full_matrices=False)
    dx, dy = vt[0]
    if dy > 0:  # point up the image
        dx, dy = -dx, -dy
    return np.arctan2(dx, -dy)


@needs_gl
@pytest.mark.parametrize("theta", [-0.15, 0.0, 0.1, 0.2])
def test_cartpole_frame_shows_the_pole_angle(theta):
    img = frame("bqlmj/CartPole-v0", [0.3, 0.0, theta, 0.0])
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    # The side camera looks at the pole's plane 11 degrees from square: angles come out within ~3%.
    assert pole_angle(img) == pytest.approx(theta, abs=0.01 + 0.03 * abs(theta))


@needs_gl
def test_frames_follow_the_state():
    a, b = frame("bqlmj/CartPole-v0", [-1.0, 0, 0, 0]), frame("bqlmj/CartPole-v0", [1.0, 0, 0, 0])
    blue = lambda img: np.nonzero((img[..., 2] > 150) & (img[..., 0] < 90))[1].mean()  # noqa: E731 -- the cart
    assert blue(b) - blue(a) > 100  # the cart moved right
    m1, m2 = frame("bqlmj/MountainCar-v0", [-0.5, 0.0]), frame("bqlmj/MountainCar-v0", [0.3, 0.0])
    assert np.abs(m1.astype(int) - m2.astype(int)).sum() > 1000
    assert not np.array_equal(frame("bqlmj/MountainCar-v0", [-0.5, 0.0], physics="mujoco"), m2)


def test_cliff_frame_puts_the_agent_in_its_cell():
    env = gym.make("bqlmj/CliffWalk-v0", render_mode="rgb_array")
    env.reset(options={"state": 25})  # row 2, column 1
    img = env.render()
    cell = env.unwrapped.CELL
    assert img.shape == (5 * cell, 12 * cell, 3)
    ys, xs = np.nonzero((img[..., 0] == 30) & (img[..., 2] == 170))
    assert (ys.mean() // cell, xs.mean() // cell) == (2, 1)
    env.step(1)  # east
    ys, xs = np.nonzero((env.render()[..., 0] == 30))
    assert xs.mean() // cell == 2


def test_render_modes_and_fps_are_declared():
    for env_id in ("bqlmj/CartPole-v0", "bqlmj/MountainCar-v0", "bqlmj/CliffWalk-v0"):
        env = gym.make(env_id, render_mode="rgb_array")
        assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] > 0


def test_human_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="needs a display"):
        gym.make("bqlmj/CartPole-v0", render_mode="human")
    from bqlmj.tasks.cliffwalk import CliffWalkEnv

    with pytest.raises(ValueError, match="render_mode must be one of"):  # (gym.make wraps it in HumanRendering)
        CliffWalkEnv(render_mode="human")


def _headless(code, **env):
    import os
    import subprocess
    import sys

    clean = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env={**clean, **env}
    )


@pytest.mark.slow
def test_headless_rendering_and_check_env_work_with_no_environment_variable():
    code = (
        "import gymnasium as gym, bqlmj, os\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "for gid, kw in (('bqlmj/CartPole-v0', {'physics': 'mujoco-native'}), ('bqlmj/MountainCar-v0', {}),"
        " ('bqlmj/CliffWalk-v0', {})):\n"
        "    env = gym.make(gid, render_mode='rgb_array', **kw); env.reset(seed=0)\n"
        "    assert env.render().ndim == 3\n"
        "    check_env(env.unwrapped); check_env(gym.make(gid, **kw).unwrapped)\n"
        "print(os.environ['MUJOCO_GL'])\n"
    )
    p = _headless(code)
    assert p.returncode == 0, p.stderr[-1500:]
    assert p.stdout.strip() in ("egl", "osmesa")


def test_rendering_without_gl_is_a_one_line_error():
    code = (
        "import gymnasium as gym, bqlmj\n"
        "env = gym.make('bqlmj/CartPole-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
        "try:\n    env.render()\nexcept RuntimeError as e:\n    print(e)\n"
    )
    p = _headless(code, MUJOCO_GL="disable")
    assert p.returncode == 0, p.stderr[-1500:]
    assert p.stdout.startswith("rgb_array rendering needs OpenGL") and len(p.stdout.strip().splitlines()) == 1
