"""Render defaults: a camera that follows the robot.

Gymnasium 1.4's ``MujocoRenderer`` ignores the XML's ``track`` camera unless it is named, and its
free camera stays where the robot started, so a running robot leaves the picture. With no camera
option given, :func:`default_camera` picks one that follows the robot: the model's ``track``
camera (``trackcom`` mode) where the robot fits its view, otherwise a tracking free camera on
the whole model's centre of mass (ManyAgentSwimmer's long chains, CoupledHalfCheetah's two
cheetahs), far enough back that the robot fills a good part of the frame. Robots fixed to the
world (Reacher, Pusher) keep Gymnasium's default view. ``camera_id``, ``camera_name`` and
``default_camera_config`` override all of this.

The renderer draws from a copy of the model whose floor is drawn out to :data:`FLOOR_HALF_SIZE`
(the assets' floors are drawn 40 m wide, and a trained cheetah runs past that edge into a void);
the simulated model, whose planes collide everywhere anyway, is not touched.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import mujoco
import numpy as np
from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

# The robot's largest extent may take this share of the view's width (the rest is margin for
# the gait, which the centre of mass does not follow exactly).
FILL = 0.75
TRACK_CAMERA = "track"
FLOOR_HALF_SIZE = 1000.0  # m


def render_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` for drawing: the world's planes drawn out to ``FLOOR_HALF_SIZE``,
    their checker squares kept at their size."""
    drawn = copy.deepcopy(model)
    planes = (drawn.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) & (drawn.geom_bodyid == 0)
    scaled: set[int] = set()
    for g in np.nonzero(planes)[0]:
        half = drawn.geom_size[g, :2].copy()
        if (half <= 0).any() or (half >= FLOOR_HALF_SIZE).all():
            continue  # drawn infinite already, or large enough
        drawn.geom_size[g, :2] = FLOOR_HALF_SIZE
        mat = drawn.geom_matid[g]
        if mat >= 0 and not drawn.mat_texuniform[mat] and mat not in scaled:
            drawn.mat_texrepeat[mat] *= FLOOR_HALF_SIZE / half
            scaled.add(mat)
    return drawn


def robot_size(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Largest extent (m) of the geoms of every body but the world, as posed now."""
    mask = model.geom_bodyid != 0
    if not mask.any():
        return float(model.stat.extent)
    pos = data.geom_xpos[mask]
    radius = model.geom_rbound[mask, None]
    lo, hi = (pos - radius).min(axis=0), (pos + radius).max(axis=0)
    return float((hi - lo).max())


def is_mobile(model: mujoco.MjModel) -> bool:
    """Whether the robot (body 1's tree) moves in the world: its root has a free or slide joint.

    Reacher's and Pusher's targets slide, but the arms are fixed to the world.
    """
    moving = (mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_SLIDE)
    root = model.jnt_bodyid == 1
    return bool(np.isin(model.jnt_type[root], moving).any())


def robot_height(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Vertical extent (m) of the geoms of every body but the world, as posed now."""
    mask = model.geom_bodyid != 0
    z, radius = data.geom_xpos[mask, 2], model.geom_rbound[mask]
    return float((z + radius).max() - (z - radius).min()) if mask.any() else 0.0


def default_camera(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, Any]:
    """``MujocoRenderer`` camera arguments that keep the robot in frame (empty: its defaults)."""
    if not is_mobile(model):
        return {}
    size = robot_size(model, data)
    track = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, TRACK_CAMERA)
    if track != -1 and model.cam_mode[track] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM:
        distance = float(np.linalg.norm(model.cam_pos[track]))
        view = 2 * distance * math.tan(math.radians(model.cam_fovy[track]) / 2)
        if size <= FILL * view:
            return {"camera_id": track}
    fovy = math.radians(model.vis.global_.fovy)
    distance = max(size / FILL / (2 * math.tan(fovy / 2)), 1.5)
    return {
        "default_camera_config": {
            "type": mujoco.mjtCamera.mjCAMERA_TRACKING,
            "trackbodyid": 0,  # the subtree of the world: the centre of mass of every robot
            "distance": distance,
            "azimuth": 90.0,  # from -y, like the XMLs' track cameras
            # flat robots (the swimmers) are seen from above, the others from the side
            "elevation": -50.0 if robot_height(model, data) < 0.25 * size else -20.0,
        },
        "tracking": True,
    }


def make_renderer(
    model: mujoco.MjModel, data: mujoco.MjData, render_kwargs: dict[str, Any]
) -> MujocoRenderer:
    """A ``MujocoRenderer`` of ``data`` for ``render_kwargs`` (width, height, camera options)."""
    model = render_model(model)
    width, height = render_kwargs.get("width", 480), render_kwargs.get("height", 480)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    camera_options = ("camera_id", "camera_name", "default_camera_config")
    if any(render_kwargs.get(k) is not None for k in camera_options):
        camera = {k: render_kwargs.get(k) for k in camera_options}
        if camera["camera_id"] is None and camera["camera_name"] is None:
            # The free camera that default_camera_config sets up (Gymnasium before 1.2 would
            # pick the XML's track camera instead).
            camera["camera_id"] = -1
    else:
        camera = default_camera(model, data)
    renderer = MujocoRenderer(
        model,
        data,
        camera.get("default_camera_config"),
        width,
        height,
        1000,
        camera.get("camera_id"),
        camera.get("camera_name"),
    )
    if camera.get("tracking"):
        # MujocoRenderer passes camera_id -1 on every frame, which resets the camera to a free
        # one; None leaves the tracking camera set from default_camera_config in place.
        renderer.camera_id = None
    return renderer
