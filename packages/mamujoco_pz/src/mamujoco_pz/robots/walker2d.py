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

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots.base import (
    chain_edges,
    gymnasium_robot,
    planar_root,
)
from mamujoco_pz.robots.locomotion import planar_upright, planar_walker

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

GLOBALS = planar_root()

ROBOT = gymnasium_robot(
    "Walker2d",
    "walker2d_v5.xml",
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
    **planar_walker(planar_upright, healthy_z_range=(0.8, 2.0), healthy_angle_range=(-1.0, 1.0)),
)
