"""Reacher: a two-link planar arm reaching for a random target (Gymnasium ``Reacher-v5``).

Partition ``2x1`` (from ``mamujoco_v1``): the upper arm ``joint0`` and the forearm ``joint1``.
As there, a joint's position is observed as ``(sin, cos)`` of its angle, and ``joint1`` also
observes the ``fingertip_dist`` category: the fingertip's position minus the target's (3
values). The globals are the target's coordinates ``target_x`` / ``target_y`` (positions only).

Reward (v5): ``reward_dist = -reward_dist_weight * |fingertip - target|`` and
``reward_ctrl = -reward_control_weight * sum(action**2)``. Never terminates; time limit 50.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.features import DerivedChannel
from mamujoco_pz.graph import Joint, Ref
from mamujoco_pz.robots.base import (
    Dynamics,
    Params,
    arm_control_reward,
    arm_qvel_reset,
    gymnasium_robot,
)

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator

# Body ids in reacher.xml (world 0, body0 1, body1 2).
BODY0, BODY1, FINGERTIP, TARGET = 1, 2, 3, 4


def _fingertip_dist(get) -> np.ndarray:
    xpos = get("xpos")
    return xpos[:, 3 * FINGERTIP : 3 * FINGERTIP + 3] - xpos[:, 3 * TARGET : 3 * TARGET + 3]


FINGERTIP_DIST = DerivedChannel(size=3, reads=("xpos",), fn=_fingertip_dist)
"""``xpos[fingertip] - xpos[target]`` (``get_body_com`` is ``xpos`` in Gymnasium)."""


class Reaching(Dynamics):
    """The v5 Reacher task: distance and control penalties, noisy arm, goal in a disc."""

    reward_keys = ("reward_dist", "reward_ctrl")
    info_keys = ()

    def reward(
        self, sim: Simulator, before: Any, action: np.ndarray, p: Params
    ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        dist = -np.linalg.norm(_fingertip_dist(sim.field), axis=1) * p["reward_dist_weight"]
        ctrl = arm_control_reward(action, p)
        return dist + ctrl, {"reward_dist": dist, "reward_ctrl": ctrl}, {}

    def reset_state(
        self, rng: np.random.Generator, init_qpos: np.ndarray, init_qvel: np.ndarray, p: Params
    ) -> tuple[np.ndarray, np.ndarray]:
        # v5 order: arm noise on all of qpos, then the goal (rejection sampled in the disc of
        # radius 0.2, overwriting the target's qpos), then velocity noise.
        qpos = rng.uniform(low=-0.1, high=0.1, size=init_qpos.size) + init_qpos
        while True:
            goal = rng.uniform(low=-0.2, high=0.2, size=2)
            if np.linalg.norm(goal) < 0.2:
                break
        qpos[-2:] = goal
        return qpos, arm_qvel_reset(rng, init_qvel, still=2)


def state_refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
    """v5: ``cos(theta), sin(theta), qpos[2:], qvel[:2], (fingertip - target)[:2]``."""
    return (
        [("qpos_cos", i) for i in range(2)]
        + [("qpos_sin", i) for i in range(2)]
        + [("qpos", i) for i in range(2, model.nq)]
        + [("qvel", i) for i in range(2)]
        + [("fingertip_dist", i) for i in range(2)]
    )


def _sin_cos(qpos: int) -> dict[str, tuple[Ref, ...]]:
    return {"qpos": (("qpos_sin", qpos), ("qpos_cos", qpos))}


JOINTS = (
    Joint("joint0", -4, -4, 0, bodies=(BODY0, BODY1), extra=_sin_cos(-4)),
    Joint(
        "joint1",
        -3,
        -3,
        1,
        bodies=(BODY1, FINGERTIP),
        extra={**_sin_cos(-3), "fingertip_dist": tuple(("fingertip_dist", i) for i in range(3))},
    ),
)

# The target is fixed during an episode: its (zero) velocities are not observed.
GLOBALS = (
    Joint("target_x", -2, -2, None, extra={"qvel": ()}),
    Joint("target_y", -1, -1, None, extra={"qvel": ()}),
)

ROBOT = gymnasium_robot(
    "Reacher",
    "reacher.xml",
    frame_skip=2,
    joints=JOINTS,
    edges=(frozenset({"joint0", "joint1"}),),
    global_joints=GLOBALS,
    partitions={"2x1": (("joint0",), ("joint1",))},
    local_categories=(("qpos", "qvel", "fingertip_dist"), ("qpos",)),
    state_refs=state_refs,
    dynamics=Reaching(),
    params={"reward_dist_weight": 1.0, "reward_control_weight": 1.0},
    derived={"fingertip_dist": FINGERTIP_DIST},
    max_episode_steps=50,
)
