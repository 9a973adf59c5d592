"""The forward-locomotion task shared by HalfCheetah, Hopper, Walker2d, Swimmer, Ant, Humanoid
and the generated ManyAgent robots.

Gymnasium v5 rewards all of these robots with the same terms, switched on per robot:

======================  ===========================================================
term                    value (per copy)
======================  ===========================================================
``reward_forward``      ``forward_reward_weight * dx / dt`` of the tracked position
``reward_ctrl``         ``-ctrl_cost_weight * sum(action**2)`` (``data.ctrl`` for Humanoid)
``reward_survive``      ``healthy_reward`` while healthy (robots with a health check)
``reward_contact``      ``-contact_cost_weight * sum(clip(cfrc_ext)**2)`` (Ant, Humanoid)
======================  ===========================================================

and sums them as v5 does, ``(forward + survive) - (ctrl + contact)``, so that rewards agree to
the last bit for a float64 action.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.robots.base import (
    Dynamics,
    OneOutcome,
    Outcome,
    Params,
    clip,
    in_range,
    qpos_qvel_state,
    row_norm2,
    row_norm2_one,
    uniform_reset,
)

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator

PositionFn = Callable[["Simulator", Params], np.ndarray]
"""``[N, 1]`` (x) or ``[N, 2]`` (x, y) position whose change is the forward velocity (it may be
a view of the simulator's state: the task copies it where it must outlive the step)."""
HealthFn = Callable[["Simulator", Params], np.ndarray]
InfoFn = Callable[["Simulator", np.ndarray], dict[str, np.ndarray]]
"""``infos(sim, velocity[N, 1 or 2]) -> {name: [N]}``: the v5 infos beyond ``x_velocity``."""
OneInfoFn = Callable[["Simulator", list[float]], dict[str, float]]
"""The same infos of a one-copy batch as Python floats, ``velocity`` a list."""


# -- tracked positions --------------------------------------------------------------------------


def root_x(sim: Simulator, p: Params) -> np.ndarray:
    """``qpos[0]`` (planar robots)."""
    return sim.field("qpos")[:, :1]


def root_xy(sim: Simulator, p: Params) -> np.ndarray:
    """``qpos[0:2]`` (Swimmer)."""
    return sim.field("qpos")[:, :2]


def main_body_xy(sim: Simulator, p: Params) -> np.ndarray:
    """``xpos[main_body, :2]`` (Ant; ``main_body`` is a body id or name)."""
    body = p["main_body"]
    if isinstance(body, str):
        body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, body)
    return sim.body_field("xpos")[:, body, :2]


def mass_center_xy(sim: Simulator, p: Params) -> np.ndarray:
    """Mass-weighted mean of ``xipos`` over bodies (Humanoid), ``[N, 2]``."""
    mass = sim.model.body_mass
    return np.einsum("b,nbj->nj", mass, sim.body_field("xipos")[:, :, :2]) / mass.sum()


# -- v5 infos -----------------------------------------------------------------------------------


def x_infos(sim: Simulator, velocity: np.ndarray) -> dict[str, np.ndarray]:
    """``x_position`` (HalfCheetah)."""
    return {"x_position": sim.field("qpos")[:, 0].copy()}


def x_z_infos(sim: Simulator, velocity: np.ndarray) -> dict[str, np.ndarray]:
    """``x_position`` and ``z_distance_from_origin`` of the planar root (Hopper, Walker2d)."""
    qpos = sim.field("qpos")
    return {
        "x_position": qpos[:, 0].copy(),
        "z_distance_from_origin": qpos[:, 1] - sim.init_qpos[1],
    }


def xy_infos(sim: Simulator, velocity: np.ndarray) -> dict[str, np.ndarray]:
    """Positions in the plane and the y velocity (Swimmer, Ant, Humanoid)."""
    xy = sim.field("qpos")[:, :2].copy()
    return {
        "x_position": xy[:, 0],
        "y_position": xy[:, 1],
        "distance_from_origin": np.hypot(xy[:, 0], xy[:, 1]),
        "y_velocity": velocity[:, 1].copy(),
    }


def x_infos_one(sim: Simulator, velocity: list[float]) -> dict[str, float]:
    return {"x_position": sim.field("qpos").item(0)}


def x_z_infos_one(sim: Simulator, velocity: list[float]) -> dict[str, float]:
    qpos = sim.field("qpos")
    return {
        "x_position": qpos.item(0),
        "z_distance_from_origin": qpos.item(1) - float(sim.init_qpos[1]),
    }


def xy_infos_one(sim: Simulator, velocity: list[float]) -> dict[str, float]:
    x, y = sim.field("qpos").tolist()[0][:2]
    return {
        "x_position": x,
        "y_position": y,
        "distance_from_origin": float(np.hypot(x, y)),  # the ufunc, as for the batch
        "y_velocity": velocity[1],
    }


@dataclass(frozen=True)
class Infos:
    """A robot's v5 infos beyond ``x_velocity``: their names and the functions computing them
    for a batch and, as Python floats, for one copy."""

    keys: tuple[str, ...]
    fn: InfoFn
    one: OneInfoFn


X_INFOS = Infos(("x_position",), x_infos, x_infos_one)
X_Z_INFOS = Infos(("x_position", "z_distance_from_origin"), x_z_infos, x_z_infos_one)
XY_INFOS = Infos(
    ("x_position", "y_position", "distance_from_origin", "y_velocity"), xy_infos, xy_infos_one
)


# -- health checks ------------------------------------------------------------------------------


def planar_upright(sim: Simulator, p: Params) -> np.ndarray:
    """The planar torso's height ``qpos[1]`` and pitch ``qpos[2]`` strictly inside
    ``healthy_z_range`` and ``healthy_angle_range`` (Walker2d v5; Hopper v5 checks more)."""
    qpos = sim.field("qpos")
    return in_range(qpos[:, 1], p["healthy_z_range"]) & in_range(
        qpos[:, 2], p["healthy_angle_range"]
    )


# -- the task -----------------------------------------------------------------------------------


@dataclass
class Locomotion(Dynamics):
    """Forward locomotion with optional health and contact terms.

    Attributes:
        position: What moves forward (its first coordinate gives the x velocity).
        reset: Reset-noise rule, ``reset(rng, qpos0, qvel0, scale)``.
        healthy: ``healthy(sim, params) -> [N] bool``, or None for robots without a health check.
        contact: "ant" (cost on cfrc_ext clipped to ``contact_force_range``), "humanoid" (cost
            on raw cfrc_ext, the cost clipped to ``contact_cost_range``) or None.
        ctrl_on_data: Take the control cost on ``data.ctrl`` as Humanoid v5 does (the same
            values as the action, in float64) instead of the action as given.
        infos: The other v5 infos (positions); reported at reset too, with zero velocity.
    """

    position: PositionFn
    reset: Callable[..., tuple[np.ndarray, np.ndarray]]
    healthy: HealthFn | None = None
    contact: str | None = None
    ctrl_on_data: bool = False
    infos: Infos | None = None

    def __post_init__(self) -> None:
        keys = ["reward_forward", "reward_ctrl"]
        if self.contact is not None:
            keys.append("reward_contact")
        if self.healthy is not None:
            keys.append("reward_survive")
        self.reward_keys = tuple(keys)
        self.info_keys = ("x_velocity", *(self.infos.keys if self.infos is not None else ()))

    def pre_step(self, sim: Simulator, p: Params) -> Any:
        return self.position(sim, p).copy()

    def reward(self, sim: Simulator, before: Any, action: np.ndarray, p: Params):
        return self.outcome(sim, before, action, p)[:3]

    def outcome(self, sim: Simulator, before: Any, action: np.ndarray, p: Params) -> Outcome:
        # The position now is also what the next step compares against (pre_step).
        after = self.position(sim, p).copy()
        velocity = (after - before) / sim.dt
        x_velocity = velocity[:, 0]
        weight = p["forward_reward_weight"]
        forward = x_velocity if weight == 1.0 else x_velocity * weight  # x * 1.0 is x
        # The costs are summed negated: -(w * c) is (-w) * c and g - (a + b) is
        # g + ((-a) + (-b)) in IEEE arithmetic, so v5's rounding is kept with fewer operations.
        ctrl_source = sim.field("ctrl") if self.ctrl_on_data else action
        neg_ctrl = -float(p["ctrl_cost_weight"]) * row_norm2(ctrl_source, ctrl_source)
        parts = {"reward_forward": forward, "reward_ctrl": neg_ctrl}
        gains, neg_costs = forward, neg_ctrl
        terminated = None
        if self.healthy is not None:
            # One health check for the survive reward and the termination.
            healthy = self.healthy(sim, p)
            survive = healthy * float(p["healthy_reward"])
            gains = gains + survive
            parts["reward_survive"] = survive
            if p.get("terminate_when_unhealthy", True):
                terminated = ~healthy
        if self.contact is not None:
            neg_contact = -self.contact_cost(sim, p)
            neg_costs = neg_costs + neg_contact
            parts["reward_contact"] = neg_contact
        infos = self._infos(sim, velocity, x_velocity)
        return Outcome(gains + neg_costs, parts, infos, terminated, after)

    def outcome_one(self, sim: Simulator, before: Any, action: np.ndarray, p: Params) -> OneOutcome:
        """:meth:`outcome` of one copy on Python floats: the same operations in the same order
        (IEEE arithmetic rounds a float64 operation alike in numpy and Python), the reductions
        by the same numpy calls. ``before`` may be :meth:`pre_step`'s array; the returned one
        is a list of floats."""
        after = self.position(sim, p).tolist()[0]
        if isinstance(before, np.ndarray):
            before = before.tolist()[0]
        dt = sim.dt
        velocity = [(a - b) / dt for a, b in zip(after, before)]
        x_velocity = velocity[0]
        forward = x_velocity * p["forward_reward_weight"]
        row = (sim.field("ctrl") if self.ctrl_on_data else action)[0]
        neg_ctrl = -float(p["ctrl_cost_weight"]) * row_norm2_one(row)
        infos = {"reward_forward": forward, "reward_ctrl": neg_ctrl}
        gains, neg_costs = forward, neg_ctrl
        terminated = None
        if self.healthy is not None:
            healthy = self.healthy(sim, p).item()
            survive = float(healthy) * float(p["healthy_reward"])
            gains = gains + survive
            infos["reward_survive"] = survive
            if p.get("terminate_when_unhealthy", True):
                terminated = not healthy
        if self.contact is not None:
            neg_contact = -self.contact_cost(sim, p).item()
            neg_costs = neg_costs + neg_contact
            infos["reward_contact"] = neg_contact
        infos["x_velocity"] = x_velocity
        if self.infos is not None:
            infos.update(self.infos.one(sim, velocity))
        return OneOutcome(gains + neg_costs, infos, terminated, after)

    def contact_cost(self, sim: Simulator, p: Params) -> np.ndarray:
        forces = sim.field("cfrc_ext")
        if self.contact == "ant":
            low, high = p["contact_force_range"]
            clipped = clip(forces, low, high)
            return p["contact_cost_weight"] * row_norm2(clipped, clipped)
        low, high = p["contact_cost_range"]
        return clip(p["contact_cost_weight"] * row_norm2(forces, forces), low, high)

    def terminated(self, sim: Simulator, p: Params) -> np.ndarray | None:
        if self.healthy is None or not p.get("terminate_when_unhealthy", True):
            return None
        return ~self.healthy(sim, p)

    def reset_state(self, rng, init_qpos, init_qvel, p):
        return self.reset(rng, init_qpos, init_qvel, p["reset_noise_scale"])

    def reset_infos(self, sim: Simulator, p: Params) -> dict[str, np.ndarray]:
        out = {k: np.zeros(sim.num_envs) for k in self.reward_keys}
        velocity = np.zeros((sim.num_envs, 2))
        out.update(self._infos(sim, velocity, velocity[:, 0]))
        return out

    def _infos(
        self, sim: Simulator, velocity: np.ndarray, x_velocity: np.ndarray
    ) -> dict[str, np.ndarray]:
        out = {"x_velocity": x_velocity}
        if self.infos is not None:
            out.update(self.infos.fn(sim, velocity))
        return out


def planar_walker(healthy: HealthFn, **health_ranges: tuple[float, float]) -> dict[str, Any]:
    """The :class:`~mamujoco_pz.robots.base.Robot` fields Hopper and Walker2d v5 share: forward
    along the root's x, ``U(-scale, scale)`` reset noise, the health check ``healthy`` with the
    robot's ``health_ranges`` defaults, x and z infos, the v5 observation (``qvel`` clipped to
    [-10, 10]) and ``mamujoco_v1``'s default observation categories."""
    return {
        "local_categories": (("qpos", "qvel"), ("qpos",)),
        "state_refs": qpos_qvel_state(skip_qpos=1, qvel_channel="qvel_clip10"),
        "dynamics": Locomotion(
            position=root_x, reset=uniform_reset, healthy=healthy, infos=X_Z_INFOS
        ),
        "params": {
            "forward_reward_weight": 1.0,
            "ctrl_cost_weight": 1e-3,
            "healthy_reward": 1.0,
            "terminate_when_unhealthy": True,
            **health_ranges,
            "reset_noise_scale": 5e-3,
        },
    }
