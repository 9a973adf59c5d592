"""The robot table: what a Multi-Agent MuJoCo robot is, as data, and the shared task terms.

A :class:`Robot` row holds the asset, frame skip, joint graph, partitions, default observation
categories, the Gymnasium v5 observation (our ``state()``) as feature references, and a
:class:`Dynamics` object with the batched reward, termination and reset rules of the v5 env.
Adding a partition is adding an entry to ``Robot.partitions``.
"""

from __future__ import annotations

import os
import threading
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import mujoco
import numpy as np

from mamujoco_pz.features import DerivedChannel
from mamujoco_pz.graph import Joint, Ref

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator

Params = Mapping[str, Any]


def gymnasium_asset(name: str) -> str:
    """Path of an XML asset shipped with Gymnasium's MuJoCo envs."""
    import gymnasium.envs.mujoco as gm

    return os.path.join(os.path.dirname(gm.__file__), "assets", name)


class Outcome(NamedTuple):
    """What :meth:`Dynamics.outcome` returns for one step of the batch."""

    reward: np.ndarray
    parts: dict[str, np.ndarray]
    """The reward parts (``infos``)."""
    extra: dict[str, np.ndarray]
    """The other ``infos``."""
    terminated: np.ndarray | None
    """``[N]`` bools (a new array), or None for a robot that never terminates."""
    before: Any = None
    """:meth:`Dynamics.pre_step` of the state after the step, or None: the core calls it."""


class OneOutcome(NamedTuple):
    """What :meth:`Dynamics.outcome_one` returns for the step of a one-copy batch."""

    reward: float
    infos: dict[str, Any]
    """The reward parts, then the other ``infos``, as scalars."""
    terminated: bool | None
    before: Any = None
    """As :attr:`Outcome.before`."""


class Dynamics:
    """Batched task rules of one robot (reward, termination, reset), mirroring Gymnasium v5.

    Every method works on the whole batch: arrays are ``[num_envs, ...]``.
    """

    reward_keys: tuple[str, ...] = ()
    """Names of the reward parts reported in ``infos`` (same keys at reset and step)."""
    info_keys: tuple[str, ...] = ()
    """Names of the other per-step infos (positions, velocities)."""

    def pre_step(self, sim: Simulator, p: Params) -> Any:
        """Quantities to remember before stepping (e.g. the x position)."""
        return None

    def reward(
        self, sim: Simulator, before: Any, action: np.ndarray, p: Params
    ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Returns ``(reward[N], reward parts, other infos)`` after a step."""
        raise NotImplementedError

    def terminated(self, sim: Simulator, p: Params) -> np.ndarray | None:
        """``[N]`` bools, or None for a robot that never terminates."""
        return None

    def outcome(self, sim: Simulator, before: Any, action: np.ndarray, p: Params) -> Outcome:
        """:meth:`reward` and :meth:`terminated` of one step together, and :meth:`pre_step` of the
        next where it falls out of the reward (what the step core calls; a robot overrides it to
        share work between the three)."""
        return Outcome(*self.reward(sim, before, action, p), self.terminated(sim, p))

    def outcome_one(self, sim: Simulator, before: Any, action: np.ndarray, p: Params) -> OneOutcome:
        """:meth:`outcome` of a one-copy batch as scalars (what the ParallelEnv's steps call).

        A robot overrides it to compute on Python floats, where numpy's per-call overhead
        dominates; the values must stay those of :meth:`outcome` to the last bit. ``before`` is
        what :meth:`pre_step` or the previous call returned.
        """
        reward, parts, extra, term, after = self.outcome(sim, before, action, p)
        infos = {k: v[0] for k, v in parts.items()}
        infos.update({k: v[0] for k, v in extra.items()})
        return OneOutcome(reward.item(), infos, None if term is None else term.item(), after)

    def reset_state(
        self, rng: np.random.Generator, init_qpos: np.ndarray, init_qvel: np.ndarray, p: Params
    ) -> tuple[np.ndarray, np.ndarray]:
        """Initial ``(qpos, qvel)`` of one copy, drawing from ``rng`` exactly as Gymnasium v5."""
        raise NotImplementedError

    def reset_infos(self, sim: Simulator, p: Params) -> dict[str, np.ndarray]:
        """Infos at reset: reward parts are zero; other infos as after a zero-length step."""
        n = sim.num_envs
        out = {k: np.zeros(n) for k in self.reward_keys}
        out.update({k: np.zeros(n) for k in self.info_keys})
        return out


def uniform_reset(
    rng: np.random.Generator, init_qpos: np.ndarray, init_qvel: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel both get ``U(-scale, scale)`` noise (Hopper, Walker2d, Swimmer, Humanoid)."""
    qpos = init_qpos + rng.uniform(low=-scale, high=scale, size=init_qpos.size)
    qvel = init_qvel + rng.uniform(low=-scale, high=scale, size=init_qvel.size)
    return qpos, qvel


def uniform_normal_reset(
    rng: np.random.Generator, init_qpos: np.ndarray, init_qvel: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """qpos gets ``U(-scale, scale)`` noise, qvel ``scale * N(0, 1)`` (HalfCheetah, Ant)."""
    qpos = init_qpos + rng.uniform(low=-scale, high=scale, size=init_qpos.size)
    qvel = init_qvel + scale * rng.standard_normal(init_qvel.size)
    return qpos, qvel


def in_range(x: np.ndarray, bounds: tuple[float, float], inclusive: bool = False) -> np.ndarray:
    """``low < x < high`` (the v5 health checks; ``inclusive``: ``low <= x <= high``, Ant's)."""
    low, high = bounds
    if inclusive:
        return (low <= x) & (x <= high)
    return (low < x) & (x < high)


def arm_control_reward(action: np.ndarray, p: Params) -> np.ndarray:
    """``-reward_control_weight * sum(action**2)`` per copy (Reacher and Pusher v5)."""
    return -np.square(action).sum(axis=1) * p["reward_control_weight"]


def arm_qvel_reset(rng: np.random.Generator, init_qvel: np.ndarray, still: int) -> np.ndarray:
    """Reacher and Pusher v5: ``U(-0.005, 0.005)`` noise on qvel, the last ``still`` entries (the
    target's or the object's and the goal's) at rest."""
    qvel = init_qvel + rng.uniform(low=-0.005, high=0.005, size=init_qvel.size)
    qvel[-still:] = 0.0
    return qvel


def clip(x: np.ndarray | float, low: float, high: float) -> np.ndarray:
    """``np.clip`` (same values, NaN included) without its Python-level overhead."""
    return np.minimum(np.maximum(x, low), high)


def row_sum(x: np.ndarray) -> np.ndarray:
    """``x.sum(axis=1)``, called directly (the same reduction, so the same rounding, as v5)."""
    return np.add.reduce(x, axis=1)


def _rowwise_dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


row_norm2 = getattr(np, "vecdot", _rowwise_dot)
"""``row_norm2(x, x)``: the squared norm of each row (``np.vecdot`` on numpy >= 2, the fastest)."""


def row_norm2_one(row: np.ndarray) -> float:
    """:data:`row_norm2` of one row, rounded alike: numpy >= 2's ``vecdot`` runs the BLAS dot
    that ``ndarray.dot`` calls (cheaper on one row); older numpy takes the batch's einsum."""
    if _HAS_VECDOT:
        return float(row.dot(row))
    return float(_rowwise_dot(row[None], row[None])[0])


_HAS_VECDOT = hasattr(np, "vecdot")


def ctrl_cost(action: np.ndarray, weight: float) -> np.ndarray:
    """``weight * sum(action**2)`` per copy (on the action as given, before ctrlrange clamping)."""
    return weight * row_norm2(action, action)


@dataclass(frozen=True)
class Robot:
    """One robot of the suite, as data.

    Attributes:
        name: Scenario name (as Gymnasium-Robotics spells it).
        gym_id: The Gymnasium v5 single-agent counterpart, or None.
        model: ``model(params) -> MjModel``; builds or loads the asset.
        frame_skip: MuJoCo steps per env step.
        joints: The actuated joints (graph nodes).
        edges: Hyper-edges as frozensets of joint labels.
        global_joints: Nodes every agent observes (the free root's coordinates).
        partitions: ``agent_conf -> tuple of agents, each a tuple of joint labels``.
        local_categories: Default observation categories per depth (the last is repeated).
        state_refs: ``state_refs(model, params) -> refs`` of the Gymnasium v5 observation.
        dynamics: Reward, termination and reset rules.
        params: Default task parameters (reward weights, noise scale ...); user kwargs override.
        derived: Robot-specific derived channels, or ``derived(model, params) -> channels``
            for channels that depend on the task parameters.
        max_episode_steps: Gymnasium's registered time limit for the v5 env.
        rne_post_constraint: Call ``mj_rnePostConstraint`` after every step (Gymnasium does;
            only needed when ``cfrc_ext`` is read, which is detected automatically too).
    """

    name: str
    gym_id: str | None
    model: Callable[[Params], mujoco.MjModel]
    frame_skip: int
    joints: tuple[Joint, ...]
    edges: tuple[frozenset[str], ...]
    global_joints: tuple[Joint, ...]
    partitions: Mapping[str, tuple[tuple[str, ...], ...]]
    local_categories: tuple[tuple[str, ...], ...]
    state_refs: Callable[[mujoco.MjModel, Params], list[Ref]]
    dynamics: Dynamics
    params: Mapping[str, Any] = field(default_factory=dict)
    derived: (
        Mapping[str, DerivedChannel]
        | Callable[[mujoco.MjModel, Params], Mapping[str, DerivedChannel]]
    ) = field(default_factory=dict)
    max_episode_steps: int = 1000
    rne_post_constraint: bool = False

    def derived_channels(self, model: mujoco.MjModel, p: Params) -> Mapping[str, DerivedChannel]:
        """The robot's derived channels for this model and these task parameters."""
        return self.derived(model, p) if callable(self.derived) else self.derived


def gymnasium_robot(name: str, asset: str, **fields: Any) -> Robot:
    """The row of a robot of Gymnasium's MuJoCo suite: ``gym_id`` is ``f"{name}-v5"`` and the
    model loads ``asset`` (a Gymnasium asset, or the task's ``xml_file``); ``fields``: the
    other :class:`Robot` fields."""
    return Robot(name=name, gym_id=f"{name}-v5", model=model_from_asset(asset), **fields)


def qpos_qvel_state(skip_qpos: int, qvel_channel: str = "qvel") -> Callable[..., list[Ref]]:
    """State refs ``qpos[skip:]`` then all of qvel (HalfCheetah, Hopper, Walker2d, Swimmer)."""

    def refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
        return [("qpos", i) for i in range(skip_qpos, model.nq)] + [
            (qvel_channel, i) for i in range(model.nv)
        ]

    return refs


# Notices MuJoCo gives about Gymnasium's own assets (half_cheetah.xml's settotalmass is what
# gives the reference masses), dropped by load_xml.
_ASSET_NOTICES = ("compiler attribute 'settotalmass' is deprecated",)
_WARNING_HANDLER_LOCK = threading.Lock()


def load_xml(path: str) -> mujoco.MjModel:
    """``mujoco.MjModel.from_xml_path(path)`` without MuJoCo's notices about Gymnasium's assets.

    MuJoCo's default warning handler prints every compiler warning and appends it to
    ``MUJOCO_LOG.TXT`` in the working directory; Gymnasium's half_cheetah.xml triggers one on
    every load. While this compiles, a handler of ours collects the warnings (the handler is
    process-wide, hence the lock; the previous one is restored): the known asset notice is
    dropped and any other warning is re-raised as a Python ``RuntimeWarning``.
    """
    messages: list[str] = []
    with _WARNING_HANDLER_LOCK:
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(messages.append)
        try:
            model = mujoco.MjModel.from_xml_path(path)
        finally:
            mujoco.set_mju_user_warning(previous)
    for message in messages:
        if not message.startswith(_ASSET_NOTICES):
            warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)
    return model


def model_from_asset(default_xml: str) -> Callable[[Params], mujoco.MjModel]:
    """A model loader reading ``params['xml_file']`` (default: a Gymnasium asset)."""

    def load(p: Params) -> mujoco.MjModel:
        xml = p.get("xml_file") or default_xml
        path = xml if os.path.isabs(xml) else gymnasium_asset(xml)
        return load_xml(path)

    return load


def planar_root(
    extra: Callable[[int], Mapping[str, tuple[Ref, ...]]] = lambda i: {},
) -> tuple[Joint, Joint, Joint]:
    """The global nodes of the planar robots (HalfCheetah, Hopper, Walker2d): the slides x, z
    and the hinge y of the root, at ``qpos`` / ``qvel`` 0, 1, 2. The x position is not
    observed (v5 excludes it); ``extra(i)`` adds per-category overrides to coordinate ``i``."""
    return (
        Joint("root_x", 0, 0, None, extra={"qpos": (), **extra(0)}),
        Joint("root_z", 1, 1, None, extra=extra(1)),
        Joint("root_y", 2, 2, None, extra=extra(2)),
    )


def free_root(label: str, address: int | None, **extra: tuple[Ref, ...]) -> Joint:
    """The global node of a free-floating torso (Ant, Humanoid, ManyAgentAnt): its height and
    orientation ``qpos[2:7]`` and its six velocities (x and y are not observed), plus
    ``extra`` categories."""
    return Joint(
        label,
        address,
        address,
        None,
        extra={
            "qpos": tuple(("qpos", i) for i in range(2, 7)),
            "qvel": tuple(("qvel", i) for i in range(6)),
            **extra,
        },
    )


def chain_edges(labels: Sequence[str]) -> tuple[frozenset[str], ...]:
    """Edges of a chain ``a - b - c ...``."""
    return tuple(frozenset(pair) for pair in zip(labels, labels[1:]))
