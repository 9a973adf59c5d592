"""Humanoid: a 3D bipedal robot with seventeen actuated joints (Gymnasium ``Humanoid-v5``).

Partition ``9|8`` (upper body: abdomen and arms; lower body: legs) is that of ``mamujoco_v1``,
with the same agent and action order. ``17x1`` (one joint per agent, in actuator order) is ours.

The joint graph is the reference's, with one correction: ``mamujoco_v1`` gives ``abdomen_y`` the
qpos / qvel address of ``abdomen_z`` and vice versa (the model's joint order is
``abdomen_z, abdomen_y``); here each node observes its own joint. ``9|8`` observations therefore
equal the reference's up to the swap of those two entries.

This module also holds the joint graph and observation shared with HumanoidStandup.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.graph import Joint, Ref
from mamujoco_pz.robots.base import (
    Dynamics,
    Params,
    Robot,
    free_root,
    gymnasium_robot,
    in_range,
    uniform_reset,
)
from mamujoco_pz.robots.locomotion import XY_INFOS, Locomotion, mass_center_xy

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator

# Bodies (0 is the world).
_TORSO, _LWAIST, _PELVIS = 1, 2, 3
_R_THIGH, _R_SHIN, _R_FOOT, _L_THIGH, _L_SHIN, _L_FOOT = 4, 5, 6, 7, 8, 9
_R_UPPER_ARM, _R_LOWER_ARM, _L_UPPER_ARM, _L_LOWER_ARM = 10, 11, 12, 13

# Actuator order: (label, address from the end of qpos / qvel, observed bodies).
_JOINTS = (
    ("abdomen_y", -16, (_TORSO, _LWAIST, _PELVIS)),
    ("abdomen_z", -17, (_TORSO, _LWAIST, _PELVIS)),
    ("abdomen_x", -15, (_PELVIS, _R_THIGH, _L_THIGH)),
    ("right_hip_x", -14, (_R_THIGH, _R_SHIN)),
    ("right_hip_z", -13, (_R_THIGH, _R_SHIN)),
    ("right_hip_y", -12, (_R_THIGH, _R_SHIN)),
    ("right_knee", -11, (_R_SHIN, _R_FOOT)),
    ("left_hip_x", -10, (_L_THIGH, _L_SHIN)),
    ("left_hip_z", -9, (_L_THIGH, _L_SHIN)),
    ("left_hip_y", -8, (_L_THIGH, _L_SHIN)),
    ("left_knee", -7, (_L_SHIN, _L_FOOT)),
    ("right_shoulder1", -6, (_TORSO, _R_UPPER_ARM, _R_LOWER_ARM)),
    ("right_shoulder2", -5, (_TORSO, _R_UPPER_ARM, _R_LOWER_ARM)),
    ("right_elbow", -4, (_R_LOWER_ARM,)),
    ("left_shoulder1", -3, (_TORSO, _L_UPPER_ARM, _L_LOWER_ARM)),
    ("left_shoulder2", -2, (_TORSO, _L_UPPER_ARM, _L_LOWER_ARM)),
    ("left_elbow", -1, (_L_LOWER_ARM,)),
)
JOINTS = tuple(
    Joint(label, addr, addr, act, bodies=bodies)
    for act, (label, addr, bodies) in enumerate(_JOINTS)
)

_ABDOMEN = ("abdomen_x", "abdomen_y", "abdomen_z")
_R_HIP = ("right_hip_x", "right_hip_y", "right_hip_z")
_L_HIP = ("left_hip_x", "left_hip_y", "left_hip_z")
_R_ARM = ("right_shoulder1", "right_shoulder2", "right_elbow")
_L_ARM = ("left_shoulder1", "left_shoulder2", "left_elbow")

# Each limb is a hyper-edge; knees join their hip, shoulders and hips join the abdomen.
EDGES = tuple(
    frozenset(e)
    for e in (
        _ABDOMEN,
        _R_HIP,
        _L_HIP,
        _L_ARM,
        _R_ARM,
        ("left_knee", *_L_HIP),
        ("right_knee", *_R_HIP),
        ("left_shoulder1", "left_shoulder2", *_ABDOMEN),
        ("right_shoulder1", "right_shoulder2", *_ABDOMEN),
        (*_ABDOMEN, *_L_HIP),
        (*_ABDOMEN, *_R_HIP),
    )
)

ROOT = free_root("root", None)
"""The free torso."""

PARTITIONS = {
    "9|8": (
        (*_ABDOMEN, "right_shoulder1", "right_shoulder2", "right_elbow", *_L_ARM),
        (*_R_HIP, "right_knee", *_L_HIP, "left_knee"),
    ),
    "17x1": tuple((label,) for label, _, _ in _JOINTS),
}

LOCAL_CATEGORIES = (("qpos", "qvel", "cinert", "cvel", "qfrc_actuator", "cfrc_ext"), ("qpos",))

OBS_FLAGS = {
    "exclude_current_positions_from_observation": True,
    "include_cinert_in_observation": True,
    "include_cvel_in_observation": True,
    "include_qfrc_actuator_in_observation": True,
    "include_cfrc_ext_in_observation": True,
}
"""The v5 observation switches of Humanoid and HumanoidStandup."""


def state_refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
    """The v5 observation: ``qpos[2:]``, ``qvel``, ``cinert[1:]``, ``cvel[1:]``,
    ``qfrc_actuator[6:]``, ``cfrc_ext[1:]`` (each flattened, switched by ``OBS_FLAGS``)."""
    skip = 2 if p["exclude_current_positions_from_observation"] else 0
    refs: list[Ref] = [("qpos", i) for i in range(skip, model.nq)]
    refs += [("qvel", i) for i in range(model.nv)]
    if p["include_cinert_in_observation"]:
        refs += [("cinert", i) for i in range(10, model.nbody * 10)]
    if p["include_cvel_in_observation"]:
        refs += [("cvel", i) for i in range(6, model.nbody * 6)]
    if p["include_qfrc_actuator_in_observation"]:
        refs += [("qfrc_actuator", i) for i in range(6, model.nv)]
    if p["include_cfrc_ext_in_observation"]:
        refs += [("cfrc_ext", i) for i in range(6, model.nbody * 6)]
    return refs


def healthy(sim: Simulator, p: Params) -> np.ndarray:
    """Humanoid v5: the torso height strictly inside ``healthy_z_range``."""
    return in_range(sim.field("qpos")[:, 2], p["healthy_z_range"])


PARAMS: dict[str, Any] = {
    "forward_reward_weight": 1.25,
    "ctrl_cost_weight": 0.1,
    "contact_cost_weight": 5e-7,
    "contact_cost_range": (-np.inf, 10.0),
    "healthy_reward": 5.0,
    "terminate_when_unhealthy": True,
    "healthy_z_range": (1.0, 2.0),
    "reset_noise_scale": 1e-2,
    **OBS_FLAGS,
}
"""Humanoid v5's task parameters and their defaults."""


def humanoid_robot(name: str, asset: str, dynamics: Dynamics, params: Params) -> Robot:
    """A task on the Humanoid body (Humanoid, HumanoidStandup): this module's joint graph,
    partitions and v5 observation, with the task's asset, rules and parameters."""
    return gymnasium_robot(
        name,
        asset,
        frame_skip=5,
        joints=JOINTS,
        edges=EDGES,
        global_joints=(ROOT,),
        partitions=PARTITIONS,
        local_categories=LOCAL_CATEGORIES,
        state_refs=state_refs,
        dynamics=dynamics,
        params=params,
        # The contact cost reads cfrc_ext even when the observation does not.
        rne_post_constraint=True,
    )


ROBOT = humanoid_robot(
    "Humanoid",
    "humanoid.xml",
    Locomotion(
        position=mass_center_xy,
        reset=uniform_reset,
        healthy=healthy,
        contact="humanoid",
        ctrl_on_data=True,
        infos=XY_INFOS,
    ),
    PARAMS,
)
