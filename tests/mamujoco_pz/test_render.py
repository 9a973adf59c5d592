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


# Robots that move in the world, each with the camera rule it exercises: the XML's track camera
# (HalfCheetah, Hopper, Humanoid) or the tracking free camera (Ant's legs, the long swimmer, the
# two coupled cheetahs).
FOLLOWED = [
    ("HalfCheetah", "6x1"),
    ("Hopper", "3x1"),
    ("Humanoid", "9|8"),
    ("Ant", "4x2"),
    ("ManyAgentSwimmer", "4x2"),
    ("CoupledHalfCheetah", "1p1"),
]


def _robot_pixels(env, floor: bool = False) -> np.ndarray:
    """Mask of the last frame's pixels that show the robot (any body but the world), or with
    ``floor`` the world's geoms."""
    import mujoco

    viewer = env._renderer._get_viewer("rgb_array")  # its camera, as the last frame left it
    # Gymnasium's segmentation overflows on NumPy 2; MuJoCo's own renderer segments the scene.
    drawn = env._renderer.model  # the model the frames are drawn from (its floor drawn wider)
    renderer = mujoco.Renderer(drawn, viewer.viewport.height, viewer.viewport.width)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(env._sim.datas[0], camera=viewer.cam)
    seg = renderer.render()
    renderer.close()
    viewer.make_context_current()
    objid, objtype = seg[..., 0], seg[..., 1]
    geom = (objtype == mujoco.mjtObj.mjOBJ_GEOM) & (objid >= 0)
    robot = np.zeros(objid.shape, bool)
    robot[geom] = (drawn.geom_bodyid[objid[geom]] != 0) != floor
    return robot


def _span(robot: np.ndarray) -> float:
    """The robot's bounding box in the frame, as its larger share of the width or height."""
    rows, cols = np.nonzero(robot)
    if rows.size == 0:
        return 0.0
    h, w = robot.shape
    return max((rows.max() - rows.min() + 1) / h, (cols.max() - cols.min() + 1) / w)


def _move_roots(env, dx: float) -> None:
    """Shift every robot of the model by ``dx`` along x (free joints and x slide joints)."""
    import mujoco

    model, data = env.model, env._sim.datas[0]
    for j in range(model.njnt):
        if model.body_parentid[model.jnt_bodyid[j]] != 0:
            continue
        free = model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
        slide_x = model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and model.jnt_axis[j][0] == 1
        if free or slide_x:
            data.qpos[model.jnt_qposadr[j]] += dx
    mujoco.mj_forward(model, data)


@pytest.mark.render
@pytest.mark.parametrize(("scenario", "conf"), FOLLOWED)
def test_default_camera_follows_the_robot(scenario, conf):
    env = parallel_env(scenario, conf, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    _render_or_skip(env)
    first = _robot_pixels(env)
    _move_roots(env, 20.0)
    env.render()
    moved = _robot_pixels(env)
    env.close()
    # the robot fills a good part of the frame at the start and is all still there 20 m away
    assert _span(first) > 0.3, _span(first)
    assert _span(moved) > 0.3 and moved.sum() > 0.7 * first.sum(), (first.sum(), moved.sum())


@pytest.mark.render
def test_floor_is_drawn_where_a_trained_cheetah_runs():
    """The assets draw their floors 40 m wide; a trained cheetah runs 100 m and more."""
    env = parallel_env("HalfCheetah", "6x1", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    _render_or_skip(env)
    start = _robot_pixels(env, floor=True).mean()
    _move_roots(env, 150.0)
    env.render()
    far = _robot_pixels(env, floor=True).mean()
    env.close()
    assert start > 0.2 and far > 0.8 * start, (start, far)


def test_camera_options_override_the_default():
    from mamujoco_pz.rendering import make_renderer

    env = parallel_env("HalfCheetah", "6x1")
    env.reset(seed=0)
    data = env._sim.datas[0]
    assert make_renderer(env.model, data, {}).camera_id == 0  # half_cheetah.xml's track camera
    chain = parallel_env("ManyAgentSwimmer", "10x2")
    chain.reset(seed=0)
    follow = make_renderer(chain.model, chain._sim.datas[0], {})
    assert follow.camera_id is None and follow.default_cam_config["trackbodyid"] == 0
    free = make_renderer(env.model, data, {"default_camera_config": {"distance": 9.0}})
    assert free.camera_id == -1 and free.default_cam_config == {"distance": 9.0}
    assert make_renderer(env.model, data, {"camera_id": -1}).camera_id == -1
    assert make_renderer(env.model, data, {"camera_name": "track"}).camera_id == 0
    fixed = parallel_env("Reacher", "2x1")  # an arm fixed to the world: Gymnasium's view
    assert make_renderer(fixed.model, fixed._sim.datas[0], {}).default_cam_config is None
