"""The joint graph of a robot and the compilation of k-hop observations into feature references.

A robot is described as data: a set of :class:`Joint` nodes (one per actuated joint, plus the
"global" pseudo-joints of the free root), hyper-edges that connect joints, and partitions that
group joints into agents. An agent at observation depth ``k`` sees the joints within ``k`` hops of
its own. This module turns that description into a flat list of *feature references*
``(channel, index)`` per agent, once, at construction; at run time an observation is a single
fancy-indexing gather over the per-step feature vector (see :mod:`mamujoco_pz.features`).

The traversal order (joints sorted by label at each depth, categories in the given order, each
body counted once per category) reproduces Gymnasium-Robotics ``mamujoco_v1`` exactly, so that
observations equal the reference's element for element.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

Ref = tuple[str, int]
"""A reference to one scalar of the per-step feature vector: ``(channel name, index)``.

Negative indices count from the end of the channel, as in numpy."""

BODY_CATEGORIES = {"cinert": 10, "cvel": 6, "cfrc_ext": 6}
"""Per-body observation categories and the number of scalars each body contributes."""

JOINT_CATEGORIES = ("qpos", "qvel", "qfrc_actuator")
"""Per-joint observation categories, indexed by the joint's qpos / qvel address."""


@dataclass(frozen=True)
class Joint:
    """One node of a robot's joint graph.

    Attributes:
        label: Unique name of the node (the MuJoCo joint name where there is one).
        qpos: Address of the joint in ``qpos`` (negative counts from the end), or None.
        qvel: Address of the joint in ``qvel`` (and ``qfrc_actuator``), or None.
        act: Index of the actuator that drives this joint, or None for global nodes.
        bodies: Body ids observed for the per-body categories (``cinert``, ``cvel``, ``cfrc_ext``).
        body_clip: If True, per-body categories read the ``<category>_clip1`` channel (values
            clipped to [-1, 1]), as the reference does for Ant's contact forces.
        extra: Per-category overrides: the exact references observed for that category instead
            of the default rule (an empty tuple hides the category for this node).
    """

    label: str
    qpos: int | None
    qvel: int | None
    act: int | None
    bodies: tuple[int, ...] = ()
    body_clip: bool = False
    extra: Mapping[str, tuple[Ref, ...]] = field(default_factory=dict)

    def refs(self, category: str) -> list[Ref]:
        """The feature references this joint contributes for ``category`` (bodies excluded)."""
        if category in self.extra:
            return list(self.extra[category])
        if category == "qpos":
            return [] if self.qpos is None else [("qpos", self.qpos)]
        if category in ("qvel", "qfrc_actuator"):
            return [] if self.qvel is None else [(category, self.qvel)]
        return []

    def body_refs(self, category: str, body: int) -> list[Ref]:
        """The references of one body for a per-body category."""
        width = BODY_CATEGORIES[category]
        channel = f"{category}_clip1" if self.body_clip else category
        return [(channel, body * width + j) for j in range(width)]


HyperEdge = frozenset
"""A set of joints that are all adjacent to each other (an edge when it has two members)."""


def joints_at_distance(
    own: Sequence[Joint],
    edges: Sequence[frozenset[str]],
    k: int,
    joints: Mapping[str, Joint],
) -> dict[int, list[Joint]]:
    """Group the joints within ``k`` hops of an agent's own joints by their distance.

    Args:
        own: The agent's joints (distance 0).
        edges: Hyper-edges as sets of joint labels.
        k: The observation depth.
        joints: Every joint of the graph by label.

    Returns:
        ``{distance: joints sorted by label}`` for distances 0..k; a joint appears once, at its
        smallest distance.
    """
    neighbours: dict[str, set[str]] = {}
    for edge in edges:
        for label in edge:
            neighbours.setdefault(label, set()).update(edge - {label})
    explored = {j.label for j in own}
    frontier = set(explored)
    out = {0: sorted(own, key=lambda j: j.label)}
    for depth in range(1, k + 1):
        frontier = set().union(*(neighbours.get(lbl, set()) for lbl in frontier)) - explored
        explored |= frontier
        out[depth] = [joints[lbl] for lbl in sorted(frontier)] if frontier else []
    return out


def resolve(joints: Sequence[Joint]) -> dict[str, Joint]:
    """Index joints by label, refusing duplicate labels."""
    out: dict[str, Joint] = {}
    for j in joints:
        if j.label in out:
            raise ValueError(f"duplicate joint label {j.label!r} in robot graph")
        out[j.label] = j
    return out


def observation_refs(
    by_depth: Mapping[int, Sequence[Joint]],
    local_categories: Sequence[Sequence[str]],
    global_joints: Sequence[Joint],
    global_categories: Sequence[str],
) -> list[Ref]:
    """The ordered feature references of one agent's observation.

    Local part: for each depth, each joint (by label), each category of that depth; per-body
    categories add each body once per category across all depths. Global part: for each global
    category, each global joint.
    """
    refs: list[Ref] = []
    seen_bodies: dict[str, set[int]] = {}
    for depth in sorted(by_depth):
        for joint in by_depth[depth]:
            for category in local_categories[depth]:
                refs.extend(_joint_category_refs(joint, category, seen_bodies))
    seen_bodies = {}
    for category in global_categories:
        for joint in global_joints:
            refs.extend(_joint_category_refs(joint, category, seen_bodies))
    return refs


def _joint_category_refs(joint: Joint, category: str, seen: dict[str, set[int]]) -> list[Ref]:
    if category in joint.extra or category in JOINT_CATEGORIES:
        return joint.refs(category)
    if category in BODY_CATEGORIES:
        out: list[Ref] = []
        done = seen.setdefault(category, set())
        for body in joint.bodies:
            if body not in done:
                out.extend(joint.body_refs(category, body))
                done.add(body)
        return out
    # A category this joint does not define (e.g. "fingertip_dist" on a joint without it).
    return []
