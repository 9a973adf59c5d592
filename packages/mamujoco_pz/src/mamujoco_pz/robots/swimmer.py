"""Swimmer: a three-link planar swimmer in a viscous fluid (Gymnasium ``Swimmer-v5``).

Partition ``2x1`` (one rotor per agent) is that of ``mamujoco_v1``, including its node labels
``rot2`` / ``rot3`` (the XML names the joints ``motor1_rot`` / ``motor2_rot``) and its per-joint
velocities: ``rot2`` observes ``qvel[0]`` (the root's x velocity) and its own ``qvel[3]``,
``rot3`` observes ``qvel[1]`` (the root's y velocity) and its own ``qvel[4]``. The global node is
the front tip's rotation ``free_body_rot``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots.base import Robot, model_from_asset, qpos_qvel_state, uniform_reset
from mamujoco_pz.robots.locomotion import XY_INFO_KEYS, Locomotion, root_xy, xy_infos

if TYPE_CHECKING:
    pass


# Reference labels; qpos / qvel addresses count from the end.
JOINTS = (
    Joint("rot2", -2, -2, 0, extra={"qvel": (("qvel", 0), ("qvel", 3))}),
    Joint("rot3", -1, -1, 1, extra={"qvel": (("qvel", 1), ("qvel", 4))}),
)

GLOBALS = (Joint("free_body_rot", 2, 2, None),)

ROBOT = Robot(
    name="Swimmer",
    gym_id="Swimmer-v5",
    model=model_from_asset("swimmer.xml"),
    frame_skip=4,
    joints=JOINTS,
    edges=(frozenset({"rot2", "rot3"}),),
    global_joints=GLOBALS,
    partitions={"2x1": (("rot2",), ("rot3",))},
    local_categories=(("qpos", "qvel"), ("qpos",)),
    state_refs=qpos_qvel_state(skip_qpos=2),
    dynamics=Locomotion(
        position=root_xy, reset=uniform_reset, infos=xy_infos, info_names=XY_INFO_KEYS
    ),
    params={
        "forward_reward_weight": 1.0,
        "ctrl_cost_weight": 1e-4,
        "reset_noise_scale": 0.1,
    },
)
