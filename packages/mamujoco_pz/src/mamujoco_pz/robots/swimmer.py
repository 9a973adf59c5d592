"""Swimmer: a three-link planar swimmer in a viscous fluid (Gymnasium ``Swimmer-v5``).

Partition ``2x1`` (one rotor per agent) is that of ``mamujoco_v1``, including its node labels
``rot2`` / ``rot3`` (the XML names the joints ``motor1_rot`` / ``motor2_rot``) and its per-joint
velocities: ``rot2`` observes ``qvel[0]`` (the root's x velocity) and its own ``qvel[3]``,
``rot3`` observes ``qvel[1]`` (the root's y velocity) and its own ``qvel[4]``. The global node is
the front tip's rotation ``free_body_rot``.
"""

from __future__ import annotations

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots.base import (
    gymnasium_robot,
    qpos_qvel_state,
    uniform_reset,
)
from mamujoco_pz.robots.locomotion import XY_INFOS, Locomotion, root_xy

DYNAMICS = Locomotion(position=root_xy, reset=uniform_reset, infos=XY_INFOS)
"""Swimmer v5's reward and reset (shared with ManyAgentSwimmer)."""

PARAMS = {"forward_reward_weight": 1.0, "ctrl_cost_weight": 1e-4, "reset_noise_scale": 0.1}
"""Swimmer v5's task parameters and their defaults."""

# Reference labels; qpos / qvel addresses count from the end.
JOINTS = (
    Joint("rot2", -2, -2, 0, extra={"qvel": (("qvel", 0), ("qvel", 3))}),
    Joint("rot3", -1, -1, 1, extra={"qvel": (("qvel", 1), ("qvel", 4))}),
)

GLOBALS = (Joint("free_body_rot", 2, 2, None),)

ROBOT = gymnasium_robot(
    "Swimmer",
    "swimmer.xml",
    frame_skip=4,
    joints=JOINTS,
    edges=(frozenset({"rot2", "rot3"}),),
    global_joints=GLOBALS,
    partitions={"2x1": (("rot2",), ("rot3",))},
    local_categories=(("qpos", "qvel"), ("qpos",)),
    state_refs=qpos_qvel_state(skip_qpos=2),
    dynamics=DYNAMICS,
    params=PARAMS,
)
