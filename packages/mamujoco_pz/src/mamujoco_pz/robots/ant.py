"""Ant: a four-legged walker with eight actuated joints (Gymnasium ``Ant-v5``).

Each leg has a hip (yaw) and an ankle (pitch) joint; the hips are joined by one hyper-edge. The
partitions ``2x4`` (front / back legs), ``2x4d`` (diagonal legs) and ``4x2`` (one leg each) are
those of ``mamujoco_v1``, with the same agent and action order. ``8x1`` (one joint per agent) is
ours: agents follow the legs in the reference's order ``hip1, ankle1, hip2, ..., ankle4`` (not
the actuator order, which starts with leg 4), so that agents ``2i, 2i + 1`` of ``8x1`` drive the
leg of agent ``i`` of ``4x2``.

As in the reference, the per-body categories an agent observes (``cfrc_ext`` by default) are
clipped to [-1, 1]; the v5 observation clips ``cfrc_ext`` to ``contact_force_range``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.features import DerivedChannel
from mamujoco_pz.graph import Joint, Ref
from mamujoco_pz.robots.base import (
    Params,
    clip,
    free_root,
    gymnasium_robot,
    in_range,
    row_sum,
    uniform_normal_reset,
)
from mamujoco_pz.robots.locomotion import XY_INFOS, Locomotion, main_body_xy

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator


def healthy(sim: Simulator, p: Params) -> np.ndarray:
    """Ant v5: the state is finite and the torso height is in ``healthy_z_range`` (inclusive)."""
    qpos, qvel = sim.field("qpos"), sim.field("qvel")
    # The sum is finite exactly when every entry is: it cannot overflow, as mj_step resets any
    # state with an entry beyond 1e10 (mjMAXVAL) before integrating it.
    finite = np.isfinite(row_sum(qpos) + row_sum(qvel))
    return finite & in_range(qpos[:, 2], p["healthy_z_range"], inclusive=True)


DYNAMICS = Locomotion(
    position=main_body_xy,
    reset=uniform_normal_reset,
    healthy=healthy,
    contact="ant",
    infos=XY_INFOS,
)
"""Ant v5's reward, termination and reset (shared with ManyAgentAnt)."""

PARAMS: dict[str, Any] = {
    "forward_reward_weight": 1.0,
    "ctrl_cost_weight": 0.5,
    "contact_cost_weight": 5e-4,
    "healthy_reward": 1.0,
    "main_body": 1,
    "terminate_when_unhealthy": True,
    "healthy_z_range": (0.2, 1.0),
    "contact_force_range": (-1.0, 1.0),
    "reset_noise_scale": 0.1,
    "exclude_current_positions_from_observation": True,
    "include_cfrc_ext_in_observation": True,
}
"""Ant v5's task parameters and their defaults."""

CONTACT_CHANNEL = "cfrc_ext_contact_range"
"""``cfrc_ext`` clipped to the task's ``contact_force_range`` (the v5 observation's clipping)."""


def derived(model: mujoco.MjModel, p: Params) -> dict[str, DerivedChannel]:
    """The contact-force channel of the v5 observation, for this ``contact_force_range``."""
    low, high = (float(v) for v in p["contact_force_range"])
    return {
        CONTACT_CHANNEL: DerivedChannel(
            model.nbody * 6,
            ("cfrc_ext",),
            lambda get: clip(get("cfrc_ext"), low, high),
            clip=("cfrc_ext", low, high),
        )
    }


def state_refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
    """The v5 observation: ``qpos[2:]``, ``qvel``, clipped ``cfrc_ext[1:]`` (flattened)."""
    skip = 2 if p["exclude_current_positions_from_observation"] else 0
    refs = [("qpos", i) for i in range(skip, model.nq)] + [("qvel", i) for i in range(model.nv)]
    if p["include_cfrc_ext_in_observation"]:
        refs += [(CONTACT_CHANNEL, i) for i in range(6, model.nbody * 6)]
    return refs


def leg_joints(leg: int, n_legs: int, first_body: int) -> tuple[Joint, Joint]:
    """The hip and ankle of leg ``leg`` (1-based) of an ant-like model.

    Legs hang from the torso (body 1) in order, each as three bodies (leg, aux, foot) from
    ``first_body``; their joints fill the end of qpos / qvel two per leg. The actuators start
    with the last leg (as in Gymnasium's ``ant.xml``), hence the rotated actuator index.
    """
    leg_body = first_body + 3 * (leg - 1)
    addr = -2 * (n_legs - leg + 1)
    act = (2 * leg) % (2 * n_legs)
    hip = Joint(f"hip{leg}", addr, addr, act, bodies=(1, leg_body), body_clip=True)
    ankle = Joint(
        f"ankle{leg}",
        addr + 1,
        addr + 1,
        act + 1,
        bodies=(leg_body, leg_body + 1, leg_body + 2),
        body_clip=True,
    )
    return hip, ankle


ROOT = free_root("root", 0)
"""The free torso."""

JOINTS = tuple(j for leg in range(1, 5) for j in leg_joints(leg, 4, first_body=2))

_LEG = {i: (f"hip{i}", f"ankle{i}") for i in range(1, 5)}


def _agents(*groups: tuple[int, ...]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(label for leg in legs for label in _LEG[leg]) for legs in groups)


EDGES = (
    *(frozenset(_LEG[i]) for i in (4, 1, 2, 3)),
    frozenset(f"hip{i}" for i in range(1, 5)),
)

ROBOT = gymnasium_robot(
    "Ant",
    "ant.xml",
    frame_skip=5,
    joints=JOINTS,
    edges=EDGES,
    global_joints=(ROOT,),
    partitions={
        "2x4": _agents((1, 2), (3, 4)),
        "2x4d": _agents((1, 4), (2, 3)),
        "4x2": _agents((1,), (2,), (3,), (4,)),
        "8x1": tuple((label,) for leg in range(1, 5) for label in _LEG[leg]),
    },
    local_categories=(("qpos", "qvel", "cfrc_ext"), ("qpos",)),
    state_refs=state_refs,
    dynamics=DYNAMICS,
    params=PARAMS,
    derived=derived,
    rne_post_constraint=True,
)
