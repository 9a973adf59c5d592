"""Hopper: a planar one-legged hopper with three actuated joints (Gymnasium ``Hopper-v5``).

Partition ``3x1`` (thigh, leg, foot; one joint per agent) is that of ``mamujoco_v1``. As there,
every velocity an agent observes (its joints' and the root's) is clipped to [-10, 10], the same
clipping the v5 observation applies to all of ``qvel``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots.base import (
    Params,
    chain_edges,
    gymnasium_robot,
    in_range,
    planar_root,
)
from mamujoco_pz.robots.locomotion import planar_upright, planar_walker

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator


def healthy(sim: Simulator, p: Params) -> np.ndarray:
    """Hopper v5: ``state_vector()[2:]``, the height and the pitch all in their ranges."""
    qpos, qvel = sim.field("qpos"), sim.field("qvel")
    # state_vector() is concat(qpos, qvel); [2:] drops the root's x and z.
    state = np.concatenate([qpos[:, 2:], qvel], axis=1)
    ok_state = in_range(state, p["healthy_state_range"]).all(axis=1)
    return ok_state & planar_upright(sim, p)


def _clipped_velocity(qvel: int) -> dict[str, tuple[tuple[str, int], ...]]:
    return {"qvel": (("qvel_clip10", qvel),)}


# Actuator order; addresses count from the end of qpos / qvel.
_LEG = ("thigh_joint", "leg_joint", "foot_joint")
JOINTS = tuple(
    Joint(name, i - 3, i - 3, i, extra=_clipped_velocity(i - 3)) for i, name in enumerate(_LEG)
)

# The root's velocities are observed clipped.
GLOBALS = planar_root(_clipped_velocity)

ROBOT = gymnasium_robot(
    "Hopper",
    "hopper.xml",
    frame_skip=4,
    joints=JOINTS,
    edges=chain_edges(("foot_joint", "leg_joint", "thigh_joint")),
    global_joints=GLOBALS,
    partitions={"3x1": tuple((name,) for name in _LEG)},
    **planar_walker(
        healthy,
        healthy_state_range=(-100.0, 100.0),
        healthy_z_range=(0.7, float("inf")),
        healthy_angle_range=(-0.2, 0.2),
    ),
)
