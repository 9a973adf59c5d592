"""Pusher: a seven-joint arm pushing a cylinder to a goal (Gymnasium ``Pusher-v5``).

Partition ``3p`` (from ``mamujoco_v1``): the shoulder (pan, lift, upper-arm roll), the elbow
(flex) and the wrist (forearm roll, wrist flex, wrist roll); the joint graph is the chain of the
seven joints in actuator order. The globals are the positions of the arm's tip, the object and
the goal (``xpos`` of their bodies, 3 values each; no velocities).

Unlike ``mamujoco_v1``, which labels both the shoulder pan and the shoulder lift nodes
``"r_wrist_roll_joint"`` (so that the order of their entries in the shoulder agent's
observation is that of Python's set iteration), every node carries its own MuJoCo joint name
and observations follow the usual by-name order.

Reward (v5): ``reward_near = -w_near * |object - tips_arm|``, ``reward_dist = -w_dist *
|object - goal|``, ``reward_ctrl = -w_ctrl * sum(action**2)``. Never terminates; time limit 100.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.graph import Joint, Ref
from mamujoco_pz.robots.base import (
    Dynamics,
    Params,
    arm_control_reward,
    arm_qvel_reset,
    chain_edges,
    gymnasium_robot,
)

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator

# Body ids in pusher_v5.xml.
TIPS_ARM, OBJECT, GOAL = 10, 11, 12

_ARM = (
    "r_shoulder_pan_joint",
    "r_shoulder_lift_joint",
    "r_upper_arm_roll_joint",
    "r_elbow_flex_joint",
    "r_forearm_roll_joint",
    "r_wrist_flex_joint",
    "r_wrist_roll_joint",
)


def _xpos_refs(body: int) -> tuple[Ref, ...]:
    return tuple(("xpos", 3 * body + j) for j in range(3))


class Pushing(Dynamics):
    """The v5 Pusher task: reach, push and control terms; the cylinder placed off the goal."""

    reward_keys = ("reward_dist", "reward_ctrl", "reward_near")
    info_keys = ()

    def reward(
        self, sim: Simulator, before: Any, action: np.ndarray, p: Params
    ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        xpos = sim.body_field("xpos")
        obj = xpos[:, OBJECT]
        near = -np.linalg.norm(obj - xpos[:, TIPS_ARM], axis=1) * p["reward_near_weight"]
        dist = -np.linalg.norm(obj - xpos[:, GOAL], axis=1) * p["reward_dist_weight"]
        ctrl = arm_control_reward(action, p)
        parts = {"reward_dist": dist, "reward_ctrl": ctrl, "reward_near": near}
        return dist + ctrl + near, parts, {}

    def reset_state(
        self, rng: np.random.Generator, init_qpos: np.ndarray, init_qvel: np.ndarray, p: Params
    ) -> tuple[np.ndarray, np.ndarray]:
        # v5: the arm starts exactly at init_qpos; the cylinder is drawn (x then y, one draw
        # each) until it is more than 0.17 from the goal at the origin; then velocity noise.
        qpos = init_qpos.copy()
        goal = np.zeros(2)
        while True:
            cylinder = np.concatenate(
                [rng.uniform(low=-0.3, high=0, size=1), rng.uniform(low=-0.2, high=0.2, size=1)]
            )
            if np.linalg.norm(cylinder - goal) > 0.17:
                break
        qpos[-4:-2] = cylinder
        qpos[-2:] = goal
        return qpos, arm_qvel_reset(rng, init_qvel, still=4)


def state_refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
    """v5: ``qpos[:7], qvel[:7]``, then the tip, object and goal body positions."""
    return (
        [("qpos", i) for i in range(7)]
        + [("qvel", i) for i in range(7)]
        + [ref for body in (TIPS_ARM, OBJECT, GOAL) for ref in _xpos_refs(body)]
    )


JOINTS = tuple(Joint(name, i, i, i) for i, name in enumerate(_ARM))

GLOBALS = tuple(
    Joint(label, None, None, None, extra={"qpos": _xpos_refs(body), "qvel": ()})
    for label, body in (("tips_arm", TIPS_ARM), ("object", OBJECT), ("goal", GOAL))
)

ROBOT = gymnasium_robot(
    "Pusher",
    "pusher_v5.xml",
    frame_skip=5,
    joints=JOINTS,
    edges=chain_edges(_ARM),
    global_joints=GLOBALS,
    partitions={"3p": (_ARM[:3], _ARM[3:4], _ARM[4:])},
    local_categories=(("qpos", "qvel"), ("qpos",)),
    state_refs=state_refs,
    dynamics=Pushing(),
    params={"reward_near_weight": 0.5, "reward_dist_weight": 1.0, "reward_control_weight": 0.1},
    max_episode_steps=100,
)
