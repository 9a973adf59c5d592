"""ManyAgentAnt: N * M two-legged Ant segments welded in a line, M consecutive segments per agent.

The model (see :func:`~mamujoco_pz.robots.generated_assets.ant_spec`) is generated for the
partition ``"NxM"`` and runs the Gymnasium ``Ant-v5`` task on it (main body: the free torso of
segment 0), as Gymnasium-Robotics' ``ManySegmentAnt`` does (``Ant-v5`` with ``xml_file=`` its
generated XML).

Joint graph, per segment ``s``: ``ankle1_s - hip1_s - hip2_s - ankle2_s``, and one hyper-edge
``{hip1_{s-1}, hip2_{s-1}, hip1_s, hip2_s}`` joining neighbouring segments. Each joint observes
``qpos``, ``qvel`` and the clipped contact forces of its leg's bodies; the global joint is the
free root (``qpos[2:7]``, ``qvel[0:6]``).

Differences from ``mamujoco_v1`` (whose observations we match where it is right):

* Its joint nodes read ``qpos`` / ``qvel`` at ``-4 + 4 * (n - 1 - s) + j`` (an offset of the wrong
  sign): only the last segment reads its own joints, the others read the free joint's or another
  segment's coordinates. Ours read each segment's own joints.
* Its inter-segment hyper-edge holds *copies* of segment ``s-1``'s hip nodes, so segment ``s``
  sees segment ``s-1`` but not the reverse (and an agent owning both re-observes its own hips at
  depth 1). Ours are two-way.
* Its global ``cfrc_ext`` (not a default category) reads the world body in a shape
  ``build_obs`` cannot concatenate; ours is the clipped external force on the free torso
  (body 1). Segment 0's torso has no geom, so this is zero unless the torso is pushed
  (``xfrc_applied``), as are the torso entries of the hips' contact forces, in both.
* Its node ``hip1_s`` drives motor ``hip2_s`` (the Ant's actuator numbering was reused for the
  generated XML, whose motors run ``hip1, ankle1, hip2, ankle2``). We keep its per-agent action
  layout - each segment's actions drive ``hip2_s, ankle2_s, hip1_s, ankle1_s`` - so the same
  actions move the same motors, while the labels say which joint each action drives.
"""

from __future__ import annotations

from mamujoco_pz.graph import Joint
from mamujoco_pz.robots import ant
from mamujoco_pz.robots.base import Robot, free_root
from mamujoco_pz.robots.generated_assets import (
    ant_body_ids,
    generated_model,
    generated_robot,
    many_segment_ant,
)

_ACTION_ORDER = ("hip2", "ankle2", "hip1", "ankle1")
"""Per segment, the joints in the order of an agent's action vector (mamujoco_v1's layout)."""
_MOTOR_ORDER = ("hip1", "ankle1", "hip2", "ankle2")
"""Per segment, the joints in qpos / motor order (as generated)."""

ROOT = free_root("free", 0, cfrc_ext=tuple(("cfrc_ext_clip1", 6 * 1 + j) for j in range(6)))
"""The free root: height and orientation, its 6 velocities, the torso's clipped external force."""


def segment_joints(segment: int, n_segs: int) -> tuple[Joint, ...]:
    """The four joints of one segment, in motor order."""
    body = ant_body_ids(segment)
    bodies = {
        "hip1": (body["torso"], body["leg1"]),
        "ankle1": (body["leg1"], body["thigh1"], body["shin1"]),
        "hip2": (body["torso"], body["leg2"]),
        "ankle2": (body["leg2"], body["thigh2"], body["shin2"]),
    }
    out = []
    for k, name in enumerate(_MOTOR_ORDER):
        address = -4 * (n_segs - segment) + k  # from the end of qpos and of qvel
        out.append(
            Joint(
                f"{name}_{segment}", address, address, 4 * segment + k, bodies[name], body_clip=True
            )
        )
    return tuple(out)


def segment_edges(segment: int) -> tuple[frozenset[str], ...]:
    """A segment's own edges, and the hyper-edge to the previous segment's hips."""
    s = segment
    edges = [
        frozenset({f"ankle1_{s}", f"hip1_{s}"}),
        frozenset({f"ankle2_{s}", f"hip2_{s}"}),
        frozenset({f"hip1_{s}", f"hip2_{s}"}),
    ]
    if s:
        edges.append(frozenset({f"hip1_{s - 1}", f"hip2_{s - 1}", f"hip1_{s}", f"hip2_{s}"}))
    return tuple(edges)


def _robot(agent_conf: str, n_agents: int, per_agent: int) -> Robot:
    n_segs = n_agents * per_agent
    joints = tuple(j for s in range(n_segs) for j in segment_joints(s, n_segs))
    agents = tuple(
        tuple(
            f"{name}_{s}"
            for s in range(a * per_agent, (a + 1) * per_agent)
            for name in _ACTION_ORDER
        )
        for a in range(n_agents)
    )
    return Robot(
        name="ManyAgentAnt",
        gym_id="Ant-v5",
        model=generated_model("ManyAgentAnt", many_segment_ant, n_segs),
        frame_skip=5,
        joints=joints,
        edges=tuple(e for s in range(n_segs) for e in segment_edges(s)),
        global_joints=(ROOT,),
        partitions={agent_conf: agents},
        local_categories=(("qpos", "qvel", "cfrc_ext"), ("qpos",)),
        # Ant v5's observation, reward, termination and reset, shared with ant.py (main body 1
        # is segment 0's free torso).
        state_refs=ant.state_refs,
        dynamics=ant.DYNAMICS,
        params=ant.PARAMS,
        derived=ant.derived,
        # The contact cost reads cfrc_ext even when the observation does not.
        rne_post_constraint=True,
    )


robot = generated_robot("ManyAgentAnt", _robot)
"""The ManyAgentAnt robot for ``agent_conf = "NxM"`` (its only partition)."""
