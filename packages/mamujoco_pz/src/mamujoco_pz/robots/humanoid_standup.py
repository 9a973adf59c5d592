"""HumanoidStandup: the Humanoid lying on the ground, rewarded for rising
(Gymnasium ``HumanoidStandup-v5``).

Same joint graph, partitions (``9|8`` of ``mamujoco_v1``, ``17x1`` ours) and observations as
:mod:`mamujoco_pz.robots.humanoid`; only the asset (initial pose) and the task differ:

=====================  =============================================================
term                   value (per copy)
=====================  =============================================================
``reward_linup``       ``uph_cost_weight * qpos[2] / model.opt.timestep``
``reward_quadctrl``    ``-ctrl_cost_weight * sum(data.ctrl**2)``
``reward_impact``      ``-clip(impact_cost_weight * sum(cfrc_ext**2), *impact_cost_range)``
(constant)             ``+1``
=====================  =============================================================

The episode never terminates. Gymnasium v5 accepts ``uph_cost_weight`` but does not apply it;
we apply it (identical at its default, 1).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from mamujoco_pz.robots.base import Dynamics, Params, clip, row_sum, uniform_reset
from mamujoco_pz.robots.humanoid import OBS_FLAGS, humanoid_robot

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator


class StandupDynamics(Dynamics):
    """HumanoidStandup v5's reward (height, control and impact terms) and reset."""

    reward_keys = ("reward_linup", "reward_quadctrl", "reward_impact")
    info_keys = ("x_position", "y_position", "z_distance_from_origin")

    def reward(self, sim: Simulator, before: Any, action: np.ndarray, p: Params):
        uph = p["uph_cost_weight"] * sim.field("qpos")[:, 2] / sim.model.opt.timestep
        ctrl = p["ctrl_cost_weight"] * row_sum(np.square(sim.field("ctrl")))
        low, high = p["impact_cost_range"]
        impact = p["impact_cost_weight"] * row_sum(np.square(sim.field("cfrc_ext")))
        impact = clip(impact, low, high)
        reward = uph - ctrl - impact + 1
        parts = {"reward_linup": uph, "reward_quadctrl": -ctrl, "reward_impact": -impact}
        return reward, parts, self._infos(sim)

    def reset_state(self, rng, init_qpos, init_qvel, p):
        return uniform_reset(rng, init_qpos, init_qvel, p["reset_noise_scale"])

    def reset_infos(self, sim: Simulator, p: Params) -> dict[str, np.ndarray]:
        out = {k: np.zeros(sim.num_envs) for k in self.reward_keys}
        out.update(self._infos(sim))
        return out

    @staticmethod
    def _infos(sim: Simulator) -> dict[str, np.ndarray]:
        xyz = sim.field("qpos")[:, :3].copy()
        return {
            "x_position": xyz[:, 0],
            "y_position": xyz[:, 1],
            "z_distance_from_origin": xyz[:, 2] - sim.init_qpos[2],
        }


PARAMS: dict[str, Any] = {
    "uph_cost_weight": 1.0,
    "ctrl_cost_weight": 0.1,
    "impact_cost_weight": 0.5e-6,
    "impact_cost_range": (-np.inf, 10.0),
    "reset_noise_scale": 1e-2,
    **OBS_FLAGS,
}
"""HumanoidStandup v5's task parameters and their defaults."""

ROBOT = humanoid_robot("HumanoidStandup", "humanoidstandup.xml", StandupDynamics(), PARAMS)
