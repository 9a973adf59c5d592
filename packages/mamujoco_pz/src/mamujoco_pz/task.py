"""A Multi-Agent MuJoCo task compiled once: robot, partition, spaces and index arrays.

Both views of the simulator core (the PettingZoo ``ParallelEnv`` and the vector env) are built
from a :class:`CompiledTask`, so they observe, act and reward identically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import mujoco
import numpy as np

from mamujoco_pz.features import RNE_FIELDS, FeatureLayout
from mamujoco_pz.graph import (
    BODY_CATEGORIES,
    JOINT_CATEGORIES,
    Joint,
    joints_at_distance,
    observation_refs,
    resolve,
)
from mamujoco_pz.robots import GENERATED, canonical_scenario, get_robot
from mamujoco_pz.robots.base import Robot

RENDER_KWARGS = ("width", "height", "camera_id", "camera_name", "default_camera_config")


@dataclass
class CompiledTask:
    """Everything about a task that does not change while it runs.

    Attributes:
        scenario, agent_conf, agent_obsk: As given (the scenario in its canonical spelling).
        robot: The robot table.
        params: The task parameters (robot defaults overridden by the user's kwargs).
        model: The compiled MuJoCo model.
        possible_agents: ``agent_0 .. agent_{n-1}``.
        partition: The joint names each agent drives, in the order of its action vector.
        max_cycles: Episode length before truncation.
        local_categories: Categories per depth (None with ``agent_obsk=None``).
        layout: The feature layout every observation and the state gather from.
        state_index: Index array of the state into the feature vector.
        obs_index: The agents' observation index arrays, concatenated.
        obs_slices: Each agent's slice of ``obs_index``.
        ctrl_from_flat: Permutation from the agents' concatenated actions to ``ctrl`` (None when
            it is the identity).
        act_dims: Each agent's action size.
        rne_post_constraint: Whether ``cfrc_ext`` must be computed after every step.
        observation_spaces, action_spaces, state_space: The spaces of one copy.
    """

    scenario: str
    agent_conf: str | None
    agent_obsk: int | None
    robot: Robot
    params: dict[str, Any]
    model: mujoco.MjModel
    possible_agents: list[str]
    partition: list[tuple[str, ...]]
    max_cycles: int
    local_categories: list[tuple[str, ...]] | None
    layout: FeatureLayout
    state_index: np.ndarray
    obs_index: np.ndarray
    obs_slices: list[slice]
    ctrl_from_flat: np.ndarray | None
    act_dims: list[int]
    rne_post_constraint: bool
    observation_spaces: dict[str, gymnasium.spaces.Box]
    action_spaces: dict[str, gymnasium.spaces.Box]
    state_space: gymnasium.spaces.Box


def adopt(view: Any, task: CompiledTask) -> None:
    """Give an env view (ParallelEnv or vector env) the task's public attributes."""
    view.task = task
    view.possible_agents = list(task.possible_agents)
    view.observation_spaces = task.observation_spaces
    view.action_spaces = task.action_spaces
    view.state_space = task.state_space
    view.max_cycles = task.max_cycles
    view.partition = task.partition  # the joint names each agent drives, in action order


def compile_task(
    scenario: str,
    agent_conf: str | None,
    agent_obsk: int | None = 1,
    agent_factorization: Mapping[str, Any] | None = None,
    local_categories: Sequence[Sequence[str]] | None = None,
    global_categories: Sequence[str] | None = None,
    max_cycles: int | None = None,
    **kwargs: Any,
) -> CompiledTask:
    """Validate the arguments of a Multi-Agent MuJoCo env and compile its task.

    Raises:
        ValueError: naming the argument that is wrong and what is allowed.
    """
    scenario = canonical_scenario(scenario)
    if agent_obsk is not None and (
        isinstance(agent_obsk, bool) or not isinstance(agent_obsk, int) or agent_obsk < 0
    ):
        raise ValueError(f"agent_obsk must be None or an int >= 0, got {agent_obsk!r}")
    robot = get_robot(scenario, agent_conf)
    params = _task_params(robot, kwargs)
    joints = resolve(robot.joints)
    parts, edges, globals_ = _partition(robot, joints, agent_conf, agent_factorization)
    model = robot.model(params)
    possible_agents = [f"agent_{i}" for i in range(len(parts))]
    cycles = robot.max_episode_steps if max_cycles is None else max_cycles
    if isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 1:
        raise ValueError(f"max_cycles must be an int >= 1, got {max_cycles!r}")

    # Observations: feature references per agent, compiled to index arrays.
    state_refs = robot.state_refs(model, params)
    cats = None
    if agent_obsk is None:
        obs_refs = [state_refs for _ in parts]
    else:
        cats = _local_categories(robot, local_categories, agent_obsk)
        if isinstance(global_categories, str):
            raise ValueError('global_categories must be a list of names, e.g. ("qpos", "qvel")')
        gcats = tuple(global_categories) if global_categories is not None else ("qpos", "qvel")
        _check_categories(robot, [*cats, gcats])
        obs_refs = [
            observation_refs(
                joints_at_distance(p, edges, agent_obsk, joints), cats, globals_, gcats
            )
            for p in parts
        ]
    layout = FeatureLayout(model, [state_refs, *obs_refs], robot.derived_channels(model, params))
    obs_index = [layout.index(r) for r in obs_refs]
    bounds = np.cumsum([0] + [len(i) for i in obs_index])

    # Actions: agent i's vector fills ctrl[act_ids_i].
    act_ids = [np.array([j.act for j in p], dtype=np.intp) for p in parts]
    perm = np.argsort(np.concatenate(act_ids))
    low, high = model.actuator_ctrlrange.astype(np.float32).T
    return CompiledTask(
        scenario=scenario,
        agent_conf=agent_conf,
        agent_obsk=agent_obsk,
        robot=robot,
        params=params,
        model=model,
        possible_agents=possible_agents,
        partition=[tuple(j.label for j in p) for p in parts],
        max_cycles=cycles,
        local_categories=cats,
        layout=layout,
        state_index=layout.index(state_refs),
        obs_index=np.concatenate(obs_index),
        obs_slices=[slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])],
        ctrl_from_flat=None if np.array_equal(perm, np.arange(len(perm))) else perm,
        act_dims=[len(a) for a in act_ids],
        rne_post_constraint=robot.rne_post_constraint or bool(layout.raw_fields & RNE_FIELDS),
        observation_spaces={
            agent: gymnasium.spaces.Box(-np.inf, np.inf, (len(idx),), np.float64)
            for agent, idx in zip(possible_agents, obs_index)
        },
        action_spaces={
            agent: gymnasium.spaces.Box(low[ids], high[ids], dtype=np.float32)
            for agent, ids in zip(possible_agents, act_ids)
        },
        state_space=gymnasium.spaces.Box(-np.inf, np.inf, (len(state_refs),), np.float64),
    )


def _task_params(robot: Robot, kwargs: Mapping[str, Any]) -> dict[str, Any]:
    allowed = set(robot.params) | {"xml_file"}
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise ValueError(
            f"unknown argument(s) {unknown} for {robot.name}; allowed: {sorted(allowed)} "
            f"and rendering options {list(RENDER_KWARGS)}"
        )
    return {**robot.params, **kwargs}


def _local_categories(
    robot: Robot, given: Sequence[Sequence[str]] | None, k: int
) -> list[tuple[str, ...]]:
    """Categories per depth 0..k: the given ones, else the robot's with the last repeated."""
    source = robot.local_categories if given is None else [tuple(c) for c in given]
    if isinstance(given, str) or (given is not None and any(isinstance(c, str) for c in given)):
        raise ValueError(
            'local_categories must be a list of lists of category names, e.g. [["qpos", "qvel"], ["qpos"]]'
        )
    if len(source) == 0:
        raise ValueError("local_categories must not be empty")
    return [tuple(source[min(d, len(source) - 1)]) for d in range(k + 1)]


def _check_categories(robot: Robot, groups: Sequence[Sequence[str]]) -> None:
    known = set(JOINT_CATEGORIES) | set(BODY_CATEGORIES)
    for j in (*robot.joints, *robot.global_joints):
        known.update(j.extra)
    for group in groups:
        for category in group:
            if category not in known:
                raise ValueError(
                    f"unknown observation category {category!r} for {robot.name}; "
                    f"allowed: {sorted(known)}"
                )


def _labels(items: Sequence[Any]) -> list[str]:
    return [getattr(x, "label", x) for x in items]


def _partition(
    robot: Robot,
    joints: Mapping[str, Joint],
    agent_conf: str | None,
    factorization: Mapping[str, Any] | None,
) -> tuple[list[list[Joint]], list[frozenset[str]], list[Joint]]:
    """Resolve the agents' joints, the graph edges and the global joints."""
    edges = list(robot.edges)
    globals_ = list(robot.global_joints)
    if factorization is not None:
        if not isinstance(factorization, Mapping) or "partition" not in factorization:
            raise ValueError(
                'agent_factorization must be a dict with a "partition" key: a list of agents, '
                "each a list of joint names"
            )
        groups = [_labels(g) for g in factorization["partition"]]
        if "edges" in factorization:
            edges = [frozenset(_labels(getattr(e, "nodes", e))) for e in factorization["edges"]]
        if "globals" in factorization:
            by_label = {j.label: j for j in robot.global_joints}
            wanted = _labels(factorization["globals"])
            bad = [g for g in wanted if g not in by_label]
            if bad:
                raise ValueError(
                    f"unknown global joint(s) {bad}; {robot.name} has {sorted(by_label)}"
                )
            globals_ = [by_label[g] for g in wanted]
        where = "agent_factorization"
    elif agent_conf is None:
        groups = [[j.label for j in robot.joints]]
        where = "agent_conf=None"
    else:
        if agent_conf not in robot.partitions:
            hint = " (any NxM with N, M >= 1)" if robot.name in GENERATED else ""
            raise ValueError(
                f"unknown agent_conf {agent_conf!r} for {robot.name}; valid: "
                f"{sorted(robot.partitions)}{hint}"
            )
        groups = [list(g) for g in robot.partitions[agent_conf]]
        where = f"agent_conf={agent_conf!r}"
    flat = [label for g in groups for label in g]
    unknown = sorted({label for label in flat if label not in joints})
    if unknown:
        raise ValueError(f"{where}: unknown joint(s) {unknown}; {robot.name} has {sorted(joints)}")
    repeated = sorted({label for label in flat if flat.count(label) > 1})
    missing = sorted(set(joints) - set(flat))
    if repeated or missing or any(len(g) == 0 for g in groups):
        raise ValueError(
            f"{where}: every actuated joint must belong to exactly one agent and no agent may be "
            f"empty; repeated: {repeated}, missing: {missing}"
        )
    for e in edges:
        bad = sorted(set(e) - set(joints) - {j.label for j in robot.global_joints})
        if bad:
            raise ValueError(f"{where}: edge with unknown joint(s) {bad}")
    return [[joints[label] for label in g] for g in groups], edges, globals_
