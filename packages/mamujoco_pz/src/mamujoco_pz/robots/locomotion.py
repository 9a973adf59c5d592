"""The forward-locomotion task shared by HalfCheetah, Hopper, Walker2d, Swimmer, Ant and Humanoid.

Gymnasium v5 rewards all of these robots with the same terms, switched on per robot:

======================  ===========================================================
term                    value (per copy)
======================  ===========================================================
``reward_forward``      ``forward_reward_weight * dx / dt`` of the tracked position
``reward_ctrl``         ``-ctrl_cost_weight * sum(action**2)`` (``data.ctrl`` for Humanoid)
``reward_survive``      ``healthy_reward`` while healthy (robots with a health check)
``reward_contact``      ``-contact_cost_weight * sum(clip(cfrc_ext)**2)`` (Ant, Humanoid)
======================  ===========================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mamujoco_pz.robots.base import Dynamics, Params, ctrl_cost

if TYPE_CHECKING:
    from mamujoco_pz.simulator import BatchSimulator

PositionFn = Callable[["BatchSimulator"], np.ndarray]
"""``[N, 1]`` (x) or ``[N, 2]`` (x, y) position whose change is the forward velocity."""
HealthFn = Callable[["BatchSimulator", Params], np.ndarray]


def root_x(sim: BatchSimulator) -> np.ndarray:
    """``qpos[0]`` (planar robots)."""
    return sim.field("qpos")[:, :1].copy()


def root_xy(sim: BatchSimulator) -> np.ndarray:
    """``qpos[0:2]`` (Swimmer)."""
    return sim.field("qpos")[:, :2].copy()


def body_xy(body: int) -> PositionFn:
    """``xpos[body, :2]`` (Ant's main body)."""

    def pos(sim: BatchSimulator) -> np.ndarray:
        return sim.body_field("xpos")[:, body, :2].copy()

    return pos


def mass_center_xy(sim: BatchSimulator) -> np.ndarray:
    """Mass-weighted mean of ``xipos`` over bodies (Humanoid), ``[N, 2]``."""
    mass = sim.model.body_mass
    xipos = sim.body_field("xipos")
    return (np.einsum("b,nbj->nj", mass, xipos) / mass.sum())[:, :2].copy()


@dataclass
class Locomotion(Dynamics):
    """Forward locomotion with optional health and contact terms.

    Attributes:
        position: What moves forward (its first coordinate is the x velocity).
        healthy: ``healthy(sim, params) -> [N] bool``, or None for robots without a health check.
        contact: "ant" (cost on clipped cfrc_ext), "humanoid" (cost on raw cfrc_ext, the cost
            clipped to a range) or None.
        ctrl_on_data: Take the control cost on ``data.ctrl`` (clamped) as Humanoid v5 does,
            instead of the raw action.
        reset: Reset-noise rule, ``reset(rng, qpos0, qvel0, scale)``.
        extra_infos: ``fn(sim, before, xy_velocity) -> dict`` of other infos.
    """

    position: PositionFn
    reset: Callable[..., tuple[np.ndarray, np.ndarray]]
    healthy: HealthFn | None = None
    contact: str | None = None
    ctrl_on_data: bool = False
    extra_infos: Callable[..., dict[str, np.ndarray]] | None = None
    extra_info_keys: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        keys = ["reward_forward", "reward_ctrl"]
        if self.contact is not None:
            keys.append("reward_contact")
        if self.healthy is not None:
            keys.append("reward_survive")
        self.reward_keys = tuple(keys)
        self.info_keys = ("x_velocity",) + tuple(self.extra_info_keys)

    def pre_step(self, sim: BatchSimulator, p: Params) -> Any:
        return self.position(sim)

    def reward(self, sim: BatchSimulator, before: Any, action: np.ndarray, p: Params):
        velocity = (self.position(sim) - before) / sim.dt
        forward = p["forward_reward_weight"] * velocity[:, 0]
        ctrl_source = sim.field("ctrl") if self.ctrl_on_data else action
        ctrl = ctrl_cost(ctrl_source, p["ctrl_cost_weight"])
        reward = forward - ctrl
        parts = {"reward_forward": forward, "reward_ctrl": -ctrl}
        if self.contact is not None:
            contact = self.contact_cost(sim, p)
            reward = reward - contact
            parts["reward_contact"] = -contact
        if self.healthy is not None:
            survive = self.healthy(sim, p) * float(p["healthy_reward"])
            reward = reward + survive
            parts["reward_survive"] = survive
        infos = {"x_velocity": velocity[:, 0]}
        if self.extra_infos is not None:
            infos.update(self.extra_infos(sim, velocity))
        return reward, parts, infos

    def contact_cost(self, sim: BatchSimulator, p: Params) -> np.ndarray:
        forces = sim.field("cfrc_ext")
        if self.contact == "ant":
            lo, hi = p["contact_force_range"]
            return p["contact_cost_weight"] * np.sum(np.square(np.clip(forces, lo, hi)), axis=1)
        lo, hi = p["contact_cost_range"]
        return np.clip(p["contact_cost_weight"] * np.sum(np.square(forces), axis=1), lo, hi)

    def terminated(self, sim: BatchSimulator, p: Params) -> np.ndarray | None:
        if self.healthy is None or not p.get("terminate_when_unhealthy", True):
            return None
        return ~self.healthy(sim, p)

    def reset_state(self, rng, init_qpos, init_qvel, p):
        return self.reset(rng, init_qpos, init_qvel, p["reset_noise_scale"])
