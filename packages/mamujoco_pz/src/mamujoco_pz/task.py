"""A Multi-Agent MuJoCo task compiled once: robot, partition, spaces and index arrays.

Both views of the simulator core (the PettingZoo ``ParallelEnv`` and the vector env) take their
task as one :class:`TaskArgs`, compile it to a :class:`CompiledTask` and step it with one
:class:`~mamujoco_pz.core.StepCore`, so they observe, act and reward identically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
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


@dataclass(frozen=True)
class TaskArgs:
    """The arguments that define a Multi-Agent MuJoCo task, as both env views take them.

    The fields are those of :class:`~mamujoco_pz.mamujoco.MaMuJoCoEnv` (see its Arguments
    table) without the rendering options; :func:`compile_task` validates them.

    Attributes:
        options: The remaining keyword arguments: v5 task parameters (``ctrl_cost_weight``,
            ``xml_file``, ...) and ``mamujoco_v1``'s ``max_episode_steps`` and ``gym_env``.
    """

    scenario: str
    agent_conf: str | None
    agent_obsk: int | None = 1
    agent_factorization: Mapping[str, Any] | None = None
    local_categories: Sequence[Sequence[str]] | None = None
    global_categories: Sequence[str] | None = None
    max_cycles: int | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(
        cls, scenario: str, agent_conf: str | None, agent_obsk: int | None = 1, **kwargs: Any
    ) -> TaskArgs:
        """The task of keyword arguments: the fields by name, every other one in ``options``."""
        named = {k: kwargs.pop(k) for k in _KEYWORD_FIELDS if k in kwargs}
        return cls(scenario, agent_conf, agent_obsk, **named, options=kwargs)

    def keywords(self) -> dict[str, Any]:
        """The arguments as one keyword dict (``options`` flattened): ``f(**args.keywords())``
        builds the same task."""
        named = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "options"}
        return {**named, **self.options}


_KEYWORD_FIELDS = tuple(f.name for f in fields(TaskArgs))[3:-1]
"""The fields after ``agent_obsk`` and before ``options``."""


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
        action_partitions: The :class:`~mamujoco_pz.graph.Joint` objects each agent drives, in
            the order of its action vector (``partition`` holds their labels).
        global_action_space: The Box of ``ctrl`` (every actuator, in actuator order).
        obs_state_index: For each entry of ``obs_index``, its position in the state, or -1
            when the entry is not part of the state.
        obs_state_bound: For each entry of ``obs_index``: inf, or the bound the state clips it
            to (a raw quantity the state holds clipped).
        state_from_obs: For each entry of the state, the first position in ``obs_index`` that
            observes it, or -1 when no agent observes it.
        state_bound: For each entry of the state: inf, or the bound to clip its observed value
            to.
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
    action_partitions: list[tuple[Joint, ...]]
    global_action_space: gymnasium.spaces.Box
    obs_state_index: np.ndarray
    obs_state_bound: np.ndarray
    state_from_obs: np.ndarray
    state_bound: np.ndarray

    # -- the state <-> observation mappings of mamujoco_v1 (gathers over precomputed indices) --

    def local_observations_from_state(self, state: Any) -> dict[str, np.ndarray]:
        """Each agent's observation, gathered from a state ``[..., state_dim]``.

        Raises:
            ValueError: when ``state`` has the wrong last dimension, or an agent observes
                entries that are not part of the state (they cannot be computed from it).
        """
        state = np.asarray(state)
        n = self.state_space.shape[0]
        if state.ndim == 0 or state.shape[-1] != n:
            raise ValueError(f"state must have shape (..., {n}), got {state.shape}")
        self._check_observations_in_state("so they cannot be computed from the state")
        flat = state[..., self.obs_state_index]
        return {a: flat[..., s] for a, s in zip(self.possible_agents, self.obs_slices)}

    def state_from_local_observations(self, observations: Mapping[str, Any]) -> np.ndarray:
        """The state ``[..., state_dim]`` the agents' observations ``{agent: [..., obs_dim]}``
        come from, each entry taken from an agent that observes it.

        Raises:
            ValueError: when an agent's observation is missing or of the wrong shape, an agent
                observes entries that are not part of the state, an entry of the state is
                observed by no agent, or two observations give one entry different values.
        """
        if not isinstance(observations, Mapping):
            raise ValueError(
                f"observations must be a dict {{agent: array}}, got {type(observations).__name__}"
            )
        agents = self.possible_agents
        if len(observations) != len(agents) or any(a not in observations for a in agents):
            missing = [a for a in agents if a not in observations]
            unknown = [a for a in observations if a not in agents]
            raise ValueError(
                f"observations must give exactly one observation per agent {agents}; "
                f"missing: {missing}, unknown: {unknown}"
            )
        parts = [np.asarray(observations[a]) for a in agents]
        lead = parts[0].shape[:-1]
        for a, x in zip(agents, parts):
            d = self.observation_spaces[a].shape[0]
            if x.ndim == 0 or x.shape[-1] != d or x.shape[:-1] != lead:
                raise ValueError(
                    f"observation of {a} must have shape {(*lead, d)} (the leading shape of "
                    f"{agents[0]}'s), got {x.shape}"
                )
        self._check_observations_in_state("so the state cannot be assembled from them")
        uncovered = np.flatnonzero(self.state_from_obs < 0)
        if len(uncovered):
            raise ValueError(
                f"entries {uncovered.tolist()} of the state ({self._describe_state(uncovered)}) "
                "are in no agent's observation, so the state cannot be assembled from the "
                "observations"
            )
        flat = np.concatenate(parts, axis=-1)
        state = flat[..., self.state_from_obs]
        np.clip(state, -self.state_bound, self.state_bound, out=state)
        # Every entry must agree with the value the state took for it (the doubly defined).
        again = state[..., self.obs_state_index]
        given = np.clip(flat, -self.obs_state_bound, self.obs_state_bound)
        conflict = (again != given) & ~(np.isnan(again) & np.isnan(given))
        if conflict.any():
            where = np.flatnonzero(conflict.reshape(-1, flat.shape[-1]).any(axis=0))
            entries = np.unique(self.obs_state_index[where])
            starts = [s.start for s in self.obs_slices]
            who = [agents[i] for i in np.unique(np.searchsorted(starts, where, "right") - 1)]
            raise ValueError(
                f"entries {entries.tolist()} of the state ({self._describe_state(entries)}) are "
                f"given different values by the observations of {who}"
            )
        return state

    def _check_observations_in_state(self, consequence: str) -> None:
        outside = self.obs_state_index < 0
        if not outside.any():
            return
        problems = []
        for agent, s in zip(self.possible_agents, self.obs_slices):
            idx = self.obs_index[s][outside[s]]
            if len(idx):
                refs = [self.layout.ref(int(i)) for i in idx]
                shown = ", ".join(f"{ch}[{j}]" for ch, j in refs[:6])
                more = f" and {len(refs) - 6} more" if len(refs) > 6 else ""
                problems.append(f"{agent} ({len(refs)}: {shown}{more})")
        raise ValueError(
            "the observations of "
            + "; ".join(problems)
            + " contain entries that are not part of the state (the Gymnasium v5 observation, "
            f"state()), {consequence}; observe only categories the state contains "
            "(local_categories / global_categories), or use agent_obsk=None"
        )

    def _describe_state(self, positions: np.ndarray) -> str:
        refs = [self.layout.ref(int(self.state_index[p])) for p in positions[:6]]
        more = f" and {len(positions) - 6} more" if len(positions) > 6 else ""
        return ", ".join(f"{ch}[{j}]" for ch, j in refs) + more


def adopt(view: Any, task: CompiledTask) -> None:
    """Give an env view (ParallelEnv or vector env) the task's public attributes."""
    view.task = task
    view.possible_agents = list(task.possible_agents)
    view.observation_spaces = task.observation_spaces
    view.action_spaces = task.action_spaces
    view.state_space = task.state_space
    view.max_cycles = task.max_cycles
    view.partition = task.partition  # the joint names each agent drives, in action order
    # mamujoco_v1's name: the joint objects (with ``.label``) each agent drives, in action order
    view.agent_action_partitions = task.action_partitions


def compile_task(args: TaskArgs) -> CompiledTask:
    """Validate the arguments of a Multi-Agent MuJoCo env and compile its task.

    ``max_episode_steps`` (in ``options``) is ``mamujoco_v1``'s name for ``max_cycles`` (it
    passes it on to ``gymnasium.make``); ``gym_env`` is accepted only as None, its
    ``mamujoco_v1`` default.

    Raises:
        ValueError: naming the argument that is wrong and what is allowed.
    """
    kwargs = dict(args.options)
    max_episode_steps = kwargs.pop("max_episode_steps", None)
    gym_env = kwargs.pop("gym_env", None)
    scenario, agent_conf, agent_obsk = args.scenario, args.agent_conf, args.agent_obsk
    local_categories, global_categories = args.local_categories, args.global_categories
    max_cycles = args.max_cycles
    if gym_env is not None:
        raise ValueError(
            "gym_env is not supported: mamujoco_pz simulates its robots itself rather than "
            "wrapping a Gymnasium env; pass the scenario name with the v5 task parameters as "
            "keyword arguments (e.g. xml_file=..., ctrl_cost_weight=...) and, for a custom "
            "partition, agent_factorization=..."
        )
    cycles_name = "max_cycles"
    if max_episode_steps is not None:
        _check_cycles("max_episode_steps", max_episode_steps)
        if max_cycles is not None:
            _check_cycles("max_cycles", max_cycles)
            if max_cycles != max_episode_steps:
                raise ValueError(
                    f"max_cycles={max_cycles!r} and max_episode_steps={max_episode_steps!r} "
                    "differ; max_episode_steps is mamujoco_v1's name for max_cycles: give one"
                )
        max_cycles, cycles_name = max_episode_steps, "max_episode_steps"
    scenario = canonical_scenario(scenario)
    if agent_obsk is not None and (
        isinstance(agent_obsk, bool) or not isinstance(agent_obsk, int) or agent_obsk < 0
    ):
        raise ValueError(f"agent_obsk must be None or an int >= 0, got {agent_obsk!r}")
    robot = get_robot(scenario, agent_conf)
    params = _task_params(robot, kwargs)
    joints = resolve(robot.joints)
    parts, edges, globals_ = _partition(robot, joints, agent_conf, args.agent_factorization)
    model = robot.model(params)
    possible_agents = [f"agent_{i}" for i in range(len(parts))]
    cycles = robot.max_episode_steps if max_cycles is None else max_cycles
    _check_cycles(cycles_name, cycles)
    cycles = int(cycles)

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

    state_index = layout.index(state_refs)
    flat_obs = np.concatenate(obs_index)
    obs_state_index, obs_state_bound, state_from_obs, state_bound = _state_mapping(
        layout, state_index, flat_obs
    )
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
        state_index=state_index,
        obs_index=flat_obs,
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
        action_partitions=[tuple(p) for p in parts],
        global_action_space=gymnasium.spaces.Box(low, high, dtype=np.float32),
        obs_state_index=obs_state_index,
        obs_state_bound=obs_state_bound,
        state_from_obs=state_from_obs,
        state_bound=state_bound,
    )


def _state_mapping(
    layout: FeatureLayout, state_index: np.ndarray, obs_index: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where each observed entry sits in the state and back (see :class:`CompiledTask`).

    Entries match when their channels hold the same values (:meth:`FeatureLayout.canonical`).
    As in ``mamujoco_v1``, a raw quantity observed by an agent also matches its clipped
    version in the state (Walker2d's velocities: the v5 observation clips them to [-10, 10],
    the agents observe them as they are): the state is then the clipped observation (exact),
    and the observation gathered from the state is exact while the quantity is within bounds.
    """
    canon = layout.canonical()
    obs_key, state_key = canon[obs_index], canon[state_index]
    obs_pos = _first_positions(state_key, layout.size)[obs_key]
    state_src = _first_positions(obs_key, layout.size)[state_key]
    raw, bound = layout.clipped_from()
    raw_of = canon[raw]  # raw_of[c]: the (canonical) raw entry of a canonical clipped entry c
    obs_bound = np.full(len(obs_index), np.inf)
    state_bound = np.full(len(state_index), np.inf)
    # Observed raw entries missing from the state: their clipped version in the state.
    lost = np.flatnonzero(obs_pos < 0)
    if len(lost):
        clipped = state_key[bound[state_key] < np.inf]
        by_raw = np.full(layout.size, -1, dtype=np.intp)
        by_raw[raw_of[clipped]] = clipped
        target = by_raw[obs_key[lost]]
        hit = lost[target >= 0]
        obs_pos[hit] = _first_positions(state_key, layout.size)[target[target >= 0]]
        obs_bound[hit] = bound[state_key[obs_pos[hit]]]
    # State entries no agent observes as they are: from an observed raw entry, clipped.
    orphan = np.flatnonzero((state_src < 0) & (bound[state_key] < np.inf))
    if len(orphan):
        src = _first_positions(obs_key, layout.size)[raw_of[state_key[orphan]]]
        hit = orphan[src >= 0]
        state_src[hit] = src[src >= 0]
        state_bound[hit] = bound[state_key[hit]]
    return obs_pos, obs_bound, state_src, state_bound


def _first_positions(index: np.ndarray, size: int) -> np.ndarray:
    """``out[f]``: the first position of feature ``f`` in ``index``, or -1 where it is absent."""
    out = np.full(size, -1, dtype=np.intp)
    features, first = np.unique(index, return_index=True)
    out[features] = first
    return out


def _check_cycles(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")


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
