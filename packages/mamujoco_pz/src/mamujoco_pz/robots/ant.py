"""Ant: a four-legged walker with eight actuated joints (Gymnasium ``Ant-v5``).

Each leg has a hip (yaw) and an ankle (pitch) joint; the hips are joined by one hyper-edge. The
partitions ``2x4`` (front / back legs), ``2x4d`` (diagonal legs) and ``4x2`` (one leg each) are
those of ``mamujoco_v1``, with the same agent and action order. ``8x1`` (one joint per agent) is
ours: agents follow the legs in the reference's order ``hip1, ankle1, hip2, ..., ankle4`` (not
the actuator order, which starts with leg 4), so that agents ``2i, 2i + 1`` of ``8x1`` drive the
leg of agent ``i`` of ``4x2``.

As in the reference, the per-body categories an agent observes (``cfrc_ext`` by default) are
clipped to [-1, 1]; the v5 observation clips ``cfrc_ext`` to ``contact_force_range``.

This module also holds :class:`XYLocomotion`, the locomotion task of the v5 robots that move on
the ground plane (reused by Humanoid and ManyAgentAnt).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.features import DerivedChannel
from mamujoco_pz.graph import Joint, Ref
from mamujoco_pz.robots.base import Params, Robot, model_from_asset, uniform_normal_reset
from mamujoco_pz.robots.locomotion import Locomotion

if TYPE_CHECKING:
    from mamujoco_pz.simulator import BatchSimulator

XY_INFO_KEYS = ("x_position", "y_position", "distance_from_origin", "x_velocity", "y_velocity")
"""The non-reward infos of Ant and Humanoid v5 (velocities are zero at reset)."""


def clip(x: np.ndarray | float, low: float, high: float) -> np.ndarray:
    """``np.clip`` (same values, NaN included) without its Python-level overhead."""
    return np.minimum(np.maximum(x, low), high)


def _row_sum(x: np.ndarray) -> np.ndarray:
    """``x.sum(axis=1)``: the same reduction, called directly."""
    return np.add.reduce(x, axis=1)


@dataclass
class XYLocomotion(Locomotion):
    """:class:`Locomotion` on the ground plane, as Ant and Humanoid v5 reward it.

    The forward reward is the x velocity of a tracked point (Ant's main body, Humanoid's mass
    centre); the infos are ``XY_INFO_KEYS``. Terms are computed and summed in v5's order,
    ``(forward + survive) - (ctrl + contact)``, so that the reward matches v5's bit for bit (for a
    float64 action; v5 takes Ant's control cost of a float32 action in float32). ``healthy`` is
    required.

    Attributes:
        body_param: Name of the task parameter that selects the tracked body (Ant's
            ``main_body``, an id or a name); None to track ``position`` instead.
    """

    body_param: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        self.info_keys = XY_INFO_KEYS

    def xy(self, sim: BatchSimulator, p: Params) -> np.ndarray:
        """``[N, 2]`` position of the tracked point."""
        if self.body_param is None:
            return self.position(sim)
        body = p[self.body_param]
        if isinstance(body, str):
            body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, body)
        return sim.body_field("xpos")[:, body, :2].copy()

    def pre_step(self, sim: BatchSimulator, p: Params) -> Any:
        return self.xy(sim, p)

    def reward(self, sim: BatchSimulator, before: Any, action: np.ndarray, p: Params):
        velocity = (self.xy(sim, p) - before) / sim.dt
        forward = velocity[:, 0] * p["forward_reward_weight"]
        ctrl_source = sim.field("ctrl") if self.ctrl_on_data else action
        # np.sum(np.square(.)) per row, as v5 (einsum may round differently).
        ctrl = p["ctrl_cost_weight"] * _row_sum(np.square(ctrl_source))
        contact = self.contact_cost(sim, p)
        survive = self.healthy(sim, p) * float(p["healthy_reward"])
        reward = (forward + survive) - (ctrl + contact)
        parts = {
            "reward_forward": forward,
            "reward_ctrl": -ctrl,
            "reward_contact": -contact,
            "reward_survive": survive,
        }
        return reward, parts, self._infos(sim, velocity)

    def contact_cost(self, sim: BatchSimulator, p: Params) -> np.ndarray:
        forces = sim.field("cfrc_ext")
        if self.contact == "ant":
            low, high = p["contact_force_range"]
            return p["contact_cost_weight"] * _row_sum(np.square(clip(forces, low, high)))
        low, high = p["contact_cost_range"]
        return clip(p["contact_cost_weight"] * _row_sum(np.square(forces)), low, high)

    def reset_infos(self, sim: BatchSimulator, p: Params) -> dict[str, np.ndarray]:
        out = {k: np.zeros(sim.num_envs) for k in self.reward_keys}
        out.update(self._infos(sim, np.zeros((sim.num_envs, 2))))
        return out

    @staticmethod
    def _infos(sim: BatchSimulator, velocity: np.ndarray) -> dict[str, np.ndarray]:
        xy = sim.field("qpos")[:, :2].copy()
        return {
            "x_position": xy[:, 0],
            "y_position": xy[:, 1],
            "distance_from_origin": np.hypot(xy[:, 0], xy[:, 1]),
            "x_velocity": velocity[:, 0],
            "y_velocity": velocity[:, 1],
        }


def healthy(sim: BatchSimulator, p: Params) -> np.ndarray:
    """Ant v5: the state is finite and the torso height is in ``healthy_z_range`` (inclusive)."""
    qpos, qvel = sim.field("qpos"), sim.field("qvel")
    low, high = p["healthy_z_range"]
    z = qpos[:, 2]
    # The sum is finite exactly when every entry is: it cannot overflow, as mj_step resets any
    # state with an entry beyond 1e10 (mjMAXVAL) before integrating it.
    finite = np.isfinite(_row_sum(qpos) + _row_sum(qvel))
    return finite & (low <= z) & (z <= high)


DYNAMICS = XYLocomotion(
    position=None,  # type: ignore[arg-type]  # tracked by body_param instead
    reset=uniform_normal_reset,
    healthy=healthy,
    contact="ant",
    body_param="main_body",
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

DERIVED: dict[str, DerivedChannel] = {}
"""Channels of ``cfrc_ext`` clipped to a non-default ``contact_force_range`` (added on demand)."""


def _contact_channel(model: mujoco.MjModel, p: Params) -> str:
    """The channel of ``cfrc_ext`` clipped to ``contact_force_range``.

    The default range has a common channel; another range gets its own derived channel,
    registered here (by range and size) because derived channels do not see the task params.
    """
    low, high = (float(v) for v in p["contact_force_range"])
    if (low, high) == (-1.0, 1.0):
        return "cfrc_ext_clip1"
    size = model.nbody * 6
    name = f"cfrc_ext_clip[{low!r},{high!r}]x{size}"
    if name not in DERIVED:
        DERIVED[name] = DerivedChannel(
            size, ("cfrc_ext",), lambda get: clip(get("cfrc_ext"), low, high)
        )
    return name


def state_refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
    """The v5 observation: ``qpos[2:]``, ``qvel``, clipped ``cfrc_ext[1:]`` (flattened)."""
    skip = 2 if p["exclude_current_positions_from_observation"] else 0
    refs = [("qpos", i) for i in range(skip, model.nq)] + [("qvel", i) for i in range(model.nv)]
    if p["include_cfrc_ext_in_observation"]:
        channel = _contact_channel(model, p)
        refs += [(channel, i) for i in range(6, model.nbody * 6)]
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


ROOT = Joint(
    "root",
    0,
    0,
    None,
    extra={
        "qpos": tuple(("qpos", i) for i in range(2, 7)),
        "qvel": tuple(("qvel", i) for i in range(6)),
    },
)
"""The free torso: its height and orientation, and its six velocities (x, y are not observed)."""

JOINTS = tuple(j for leg in range(1, 5) for j in leg_joints(leg, 4, first_body=2))

_LEG = {i: (f"hip{i}", f"ankle{i}") for i in range(1, 5)}


def _agents(*groups: tuple[int, ...]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(label for leg in legs for label in _LEG[leg]) for legs in groups)


EDGES = (
    *(frozenset(_LEG[i]) for i in (4, 1, 2, 3)),
    frozenset(f"hip{i}" for i in range(1, 5)),
)

ROBOT = Robot(
    name="Ant",
    gym_id="Ant-v5",
    model=model_from_asset("ant.xml"),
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
    derived=DERIVED,
    max_episode_steps=1000,
    rne_post_constraint=True,
)
