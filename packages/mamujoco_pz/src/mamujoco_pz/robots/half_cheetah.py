"""HalfCheetah: a planar cat-like runner with six actuated joints (Gymnasium ``HalfCheetah-v5``)."""

from __future__ import annotations

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots.base import (
    chain_edges,
    gymnasium_robot,
    planar_root,
    qpos_qvel_state,
    uniform_normal_reset,
)
from mamujoco_pz.robots.locomotion import X_INFOS, Locomotion, root_x

# Back leg then front leg, in actuator order; addresses count from the end of qpos / qvel.
_LEGS = ("bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")
JOINTS = tuple(Joint(name, i - 6, i - 6, i) for i, name in enumerate(_LEGS))

GLOBALS = planar_root()

ROBOT = gymnasium_robot(
    "HalfCheetah",
    "half_cheetah.xml",
    frame_skip=5,
    joints=JOINTS,
    # foot - shin - thigh (back) - thigh (front) - shin - foot
    edges=chain_edges(("bfoot", "bshin", "bthigh", "fthigh", "fshin", "ffoot")),
    global_joints=GLOBALS,
    partitions={
        "2x3": (("bthigh", "bshin", "bfoot"), ("fthigh", "fshin", "ffoot")),
        # Not in mamujoco_v1; the grouping of the original multiagent_mujoco (MACO) 3x2.
        "3x2": (("bshin", "bfoot"), ("bthigh", "ffoot"), ("fthigh", "fshin")),
        "6x1": tuple((name,) for name in _LEGS),
    },
    local_categories=(("qpos", "qvel"), ("qpos",)),
    state_refs=qpos_qvel_state(skip_qpos=1),
    dynamics=Locomotion(position=root_x, reset=uniform_normal_reset, infos=X_INFOS),
    params={
        "forward_reward_weight": 1.0,
        "ctrl_cost_weight": 0.1,
        "reset_noise_scale": 0.1,
    },
)
