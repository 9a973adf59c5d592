"""ManyAgentSwimmer: a Swimmer with N * M actuated links, M consecutive links per agent.

The model (see :func:`~mamujoco_pz.robots.generated_assets.swimmer_spec`) is generated for the
partition ``"NxM"`` and runs the Gymnasium ``Swimmer-v5`` task on it, as Gymnasium-Robotics'
``ManySegmentSwimmer`` does (``Swimmer-v5`` with ``xml_file=`` its generated XML). The joint graph
is the chain ``rot0 - rot1 - ... - rot{N*M-1}``; agent ``i`` drives ``rot{i*M} .. rot{i*M+M-1}``.
As in the reference there are no global joints: agents do not observe the head's heading.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots import generated_assets
from mamujoco_pz.robots.base import Params, Robot, chain_edges, qpos_qvel_state, uniform_reset
from mamujoco_pz.robots.locomotion import XY_INFO_KEYS, Locomotion, root_xy, xy_infos

if TYPE_CHECKING:
    import mujoco


def _model(n_segs: int):
    def load(p: Params) -> mujoco.MjModel:
        if p.get("xml_file"):
            raise ValueError(
                "ManyAgentSwimmer generates its model from agent_conf; xml_file is not supported"
            )
        return generated_assets.many_segment_swimmer(n_segs)

    return load


def robot(agent_conf: str | None) -> Robot:
    """The ManyAgentSwimmer robot for ``agent_conf = "NxM"`` (its only partition).

    Raises:
        ValueError: ``agent_conf`` is not ``"NxM"`` with integers N, M >= 1.
    """
    generated_assets.parse_agent_conf("ManyAgentSwimmer", agent_conf)
    return _robot(agent_conf)


@functools.lru_cache(maxsize=64)
def _robot(agent_conf: str) -> Robot:
    n_agents, per_agent = generated_assets.parse_agent_conf("ManyAgentSwimmer", agent_conf)
    n_segs = n_agents * per_agent
    labels = tuple(f"rot{i}" for i in range(n_segs))
    # The hinges are the last n_segs coordinates (after slider x, slider y and the root hinge).
    joints = tuple(Joint(label, i - n_segs, i - n_segs, i) for i, label in enumerate(labels))
    return Robot(
        name="ManyAgentSwimmer",
        gym_id="Swimmer-v5",
        model=_model(n_segs),
        frame_skip=4,
        joints=joints,
        edges=chain_edges(labels),
        global_joints=(),
        partitions={
            agent_conf: tuple(labels[a * per_agent : (a + 1) * per_agent] for a in range(n_agents))
        },
        local_categories=(("qpos", "qvel"), ("qpos",)),
        state_refs=qpos_qvel_state(skip_qpos=2),
        # Swimmer v5's task and infos, as in swimmer.py.
        dynamics=Locomotion(
            position=root_xy, reset=uniform_reset, infos=xy_infos, info_names=XY_INFO_KEYS
        ),
        params={
            "forward_reward_weight": 1.0,
            "ctrl_cost_weight": 1e-4,
            "reset_noise_scale": 0.1,
        },
    )
