"""Walker2d: a planar biped with six actuated joints (Gymnasium ``Walker2d-v5``).

The joint graph is the chain ``foot - leg - thigh - thigh_left - leg_left - foot_left`` (the
two hips are adjacent). Partitions:

- ``2x3`` (from ``mamujoco_v1``): the right leg ``(foot, leg, thigh)`` and the left leg
  ``(foot_left, leg_left, thigh_left)``; each agent's actions are in that (foot-first) order,
  as in the reference.
- ``3x2`` (ours): contiguous pairs along the chain, ``(foot, leg)``, ``(thigh, thigh_left)``,
  ``(leg_left, foot_left)``, i.e. the right shin, the hips and the left shin; each agent's
  actions are in actuator order (``leg`` before ``foot``, ``thigh`` before ``thigh_left``).
- ``6x1`` (ours): one joint per agent, in actuator order.

As in ``mamujoco_v1``, agents observe the raw joint and root velocities, while the v5
observation (our ``state()``) clips all of ``qvel`` to [-10, 10].
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots.base import (
    Params,
    Robot,
    chain_edges,
    model_from_asset,
    qpos_qvel_state,
    uniform_reset,
)
from mamujoco_pz.robots.locomotion import X_Z_INFO_KEYS, Locomotion, root_x, x_z_infos

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator


def healthy(sim: Simulator, p: Params) -> np.ndarray:
    """Walker2d v5: the torso height and pitch strictly inside their ranges."""
    qpos = sim.field("qpos")
    (zlo, zhi), (alo, ahi) = p["healthy_z_range"], p["healthy_angle_range"]
    z, angle = qpos[:, 1], qpos[:, 2]
    return (zlo < z) & (z < zhi) & (alo < angle) & (angle < ahi)


# Actuator order; addresses count from the end of qpos / qvel.
_ACTUATED = (
    "thigh_joint",
    "leg_joint",
    "foot_joint",
    "thigh_left_joint",
    "leg_left_joint",
    "foot_left_joint",
)
JOINTS = tuple(Joint(name, i - 6, i - 6, i) for i, name in enumerate(_ACTUATED))

# The root's x position is not observed (v5 excludes it); z, pitch and all velocities are.
GLOBALS = (
    Joint("root_x", 0, 0, None, extra={"qpos": ()}),
    Joint("root_z", 1, 1, None),
    Joint("root_y", 2, 2, None),
)

ROBOT = Robot(
    name="Walker2d",
    gym_id="Walker2d-v5",
    model=model_from_asset("walker2d_v5.xml"),
    frame_skip=4,
    joints=JOINTS,
    edges=chain_edges(
        (
            "foot_joint",
            "leg_joint",
            "thigh_joint",
            "thigh_left_joint",
            "leg_left_joint",
            "foot_left_joint",
        )
    ),
    global_joints=GLOBALS,
    partitions={
        "2x3": (
            ("foot_joint", "leg_joint", "thigh_joint"),
            ("foot_left_joint", "leg_left_joint", "thigh_left_joint"),
        ),
        "3x2": (
            ("leg_joint", "foot_joint"),
            ("thigh_joint", "thigh_left_joint"),
            ("leg_left_joint", "foot_left_joint"),
        ),
        "6x1": tuple((name,) for name in _ACTUATED),
    },
    local_categories=(("qpos", "qvel"), ("qpos",)),
    state_refs=qpos_qvel_state(skip_qpos=1, qvel_channel="qvel_clip10"),
    dynamics=Locomotion(
        position=root_x,
        reset=uniform_reset,
        healthy=healthy,
        infos=x_z_infos,
        info_names=X_Z_INFO_KEYS,
    ),
    params={
        "forward_reward_weight": 1.0,
        "ctrl_cost_weight": 1e-3,
        "healthy_reward": 1.0,
        "terminate_when_unhealthy": True,
        "healthy_z_range": (0.8, 2.0),
        "healthy_angle_range": (-1.0, 1.0),
        "reset_noise_scale": 5e-3,
    },
)
