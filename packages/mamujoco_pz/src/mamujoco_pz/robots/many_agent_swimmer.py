"""ManyAgentSwimmer: a Swimmer with N * M actuated links, M consecutive links per agent.

The model (see :func:`~mamujoco_pz.robots.generated_assets.swimmer_spec`) is generated for the
partition ``"NxM"`` and runs the Gymnasium ``Swimmer-v5`` task on it, as Gymnasium-Robotics'
``ManySegmentSwimmer`` does (``Swimmer-v5`` with ``xml_file=`` its generated XML). The joint graph
is the chain ``rot0 - rot1 - ... - rot{N*M-1}``; agent ``i`` drives ``rot{i*M} .. rot{i*M+M-1}``.
As in the reference there are no global joints: agents do not observe the head's heading.
"""

from __future__ import annotations

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots import swimmer
from mamujoco_pz.robots.base import Robot, chain_edges, qpos_qvel_state
from mamujoco_pz.robots.generated_assets import (
    generated_model,
    generated_robot,
    many_segment_swimmer,
)


def _robot(agent_conf: str, n_agents: int, per_agent: int) -> Robot:
    n_segs = n_agents * per_agent
    labels = tuple(f"rot{i}" for i in range(n_segs))
    # The hinges are the last n_segs coordinates (after slider x, slider y and the root hinge).
    joints = tuple(Joint(label, i - n_segs, i - n_segs, i) for i, label in enumerate(labels))
    return Robot(
        name="ManyAgentSwimmer",
        gym_id="Swimmer-v5",
        model=generated_model("ManyAgentSwimmer", many_segment_swimmer, n_segs),
        frame_skip=4,
        joints=joints,
        edges=chain_edges(labels),
        global_joints=(),
        partitions={
            agent_conf: tuple(labels[a * per_agent : (a + 1) * per_agent] for a in range(n_agents))
        },
        local_categories=(("qpos", "qvel"), ("qpos",)),
        state_refs=qpos_qvel_state(skip_qpos=2),
        # Swimmer v5's task and infos, shared with swimmer.py.
        dynamics=swimmer.DYNAMICS,
        params=swimmer.PARAMS,
    )


robot = generated_robot("ManyAgentSwimmer", _robot)
"""The ManyAgentSwimmer robot for ``agent_conf = "NxM"`` (its only partition)."""
