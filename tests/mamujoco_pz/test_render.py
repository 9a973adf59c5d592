"""Rendering (rgb_array, depth_array); skipped cleanly where no OpenGL context can be made."""

from __future__ import annotations

import numpy as np
import pytest

from mamujoco_pz import parallel_env


def _render_or_skip(env):
    try:
        return env.render()
    except Exception as exc:  # no GL context on this machine (set MUJOCO_GL=egl or osmesa)
        pytest.skip(f"rendering unavailable: {exc}")


@pytest.mark.render
def test_rgb_array_frame_changes_as_robot_moves():
    env = parallel_env("HalfCheetah", "6x1", render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    first = _render_or_skip(env)
    assert first.shape == (64, 96, 3) and first.dtype == np.uint8
    for _ in range(20):
        env.step({a: np.ones(1, np.float32) for a in env.agents})
    second = env.render()
    assert not np.array_equal(first, second)
    env.close()


@pytest.mark.render
def test_depth_array():
    env = parallel_env("HalfCheetah", "2x3", render_mode="depth_array", width=32, height=32)
    env.reset(seed=0)
    depth = _render_or_skip(env)
    assert depth.shape == (32, 32) and np.isfinite(depth).all()
    env.close()


def test_render_without_mode_returns_none():
    env = parallel_env("HalfCheetah", "2x3")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
