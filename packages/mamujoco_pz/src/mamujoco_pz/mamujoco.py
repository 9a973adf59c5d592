"""Multi-Agent MuJoCo as a PettingZoo ``ParallelEnv`` (the one-copy view of the simulator core)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from operator import attrgetter
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv

from mamujoco_pz.agent_spaces import AgentSpaces
from mamujoco_pz.core import StepCore
from mamujoco_pz.simulator import BatchSimulator
from mamujoco_pz.task import RENDER_KWARGS, TaskArgs, adopt, compile_task

RENDER_MODES = ("human", "rgb_array", "depth_array")
_COPY_0 = np.zeros(1, dtype=np.intp)
_SHAPE_KIND = attrgetter("shape", "dtype.kind")


class MaMuJoCoEnv(AgentSpaces, ParallelEnv, EzPickle):
    """Multi-Agent MuJoCo: one MuJoCo robot whose actuators are split among cooperating agents.

    ## Description
    Every robot of Gymnasium's MuJoCo suite (and a few generated ones) is partitioned into
    agents: each agent drives a subset of the actuators and observes the joints within
    ``agent_obsk`` hops of its own in the robot's joint graph, plus the robot's global
    coordinates. All agents receive the same team reward. The robot, its reward terms,
    termination and reset noise are exactly those of the Gymnasium ``-v5`` env, and the
    per-agent observations are those of Gymnasium-Robotics ``mamujoco_v1`` for the partitions
    it builds correctly. ``docs/envs.md`` lists every scenario and partition.

    ## Action Space
    | agent | space | meaning |
    |-------|-------|---------|
    | ``agent_i`` | ``Box(ctrlrange low, ctrlrange high, (len(partition_i),), float32)`` | the torques of agent *i*'s actuators, in partition order |

    Actions outside the ctrlrange are clamped by MuJoCo (``ctrllimited``) before they act on the
    robot; the control cost is taken on the action as given, as in Gymnasium v5.

    ## Observation Space
    ``Box(-inf, inf, (obs_dim_i,), float64)`` per agent: for depth ``k = 0..agent_obsk``, each
    joint at distance ``k`` (sorted by name) contributes the categories ``local_categories[k]``
    (``qpos``, ``qvel``, ``qfrc_actuator``; per-body ``cinert``, ``cvel``, ``cfrc_ext`` count each
    body once); then every global joint contributes ``global_categories``. With
    ``agent_obsk=None`` every agent observes the full state. ``state()`` is the Gymnasium v5
    observation of the robot (``state_space``).

    ## Rewards
    The v5 reward of the robot, shared by every agent; its parts (``reward_forward``,
    ``reward_ctrl``, ...) are in each agent's ``infos``.

    ## Episode End
    - Termination: the v5 health check of the robot fails (Hopper, Walker2d, Ant, Humanoid),
      shared by all agents.
    - Truncation: ``max_cycles`` steps (default: the v5 time limit, 1000; Reacher 50; Pusher 100),
      or the simulation went unstable (``infos[agent]["unstable"]`` is True; non-finite values
      in the observation are replaced by 0).

    ## Arguments
    | argument | default | meaning |
    |----------|---------|---------|
    | ``scenario`` | - | robot: ``Ant``, ``HalfCheetah``, ``Hopper``, ``Humanoid``, ``HumanoidStandup``, ``Pusher``, ``Reacher``, ``Swimmer``, ``Walker2d``, ``ManyAgentSwimmer``, ``ManyAgentAnt``, ``CoupledHalfCheetah`` (Gymnasium-Robotics' ``ManySegment*`` names are accepted) |
    | ``agent_conf`` | - | partition, e.g. ``"6x1"``; ``None``: one agent drives every actuator |
    | ``agent_obsk`` | 1 | observation depth in the joint graph; ``None``: full state |
    | ``agent_factorization`` | None | a custom partition: ``{"partition": [[joint, ...], ...]}`` (optional ``"edges"``, ``"globals"``); joints by name (or objects with a ``label``) |
    | ``local_categories`` | robot's | categories per depth, e.g. ``[["qpos", "qvel"], ["qpos"]]`` |
    | ``global_categories`` | ``("qpos", "qvel")`` | categories of the global joints |
    | ``render_mode`` | None | ``"human"``, ``"rgb_array"`` or ``"depth_array"`` |
    | ``max_cycles`` | v5 limit | episode length before truncation |
    | ``max_episode_steps`` | None | ``mamujoco_v1``'s name for ``max_cycles`` (it passes it on to ``gymnasium.make``); giving both with different values is an error |
    | ``gym_env`` | None | ``mamujoco_v1``'s third-party ``MujocoEnv`` to factorize: only None is accepted (we simulate our robots ourselves; use ``xml_file`` / task parameters and ``agent_factorization``) |
    | ``**kwargs`` | robot's | v5 task parameters (``ctrl_cost_weight``, ``reset_noise_scale``, ...) and ``width``, ``height``, ``camera_id``, ``camera_name``, ``default_camera_config`` for rendering (default: a camera that follows the robot; see ``mamujoco_pz.rendering``) |

    ## ``mamujoco_v1`` attributes
    | attribute | what |
    |-----------|------|
    | ``agent_action_partitions`` | per agent, a tuple of its joints (:class:`~mamujoco_pz.graph.Joint`, with ``.label``) in action order (``partition``: the labels) |
    | ``single_agent_env`` | a read-only :class:`SingleAgentView`: the global ``action_space`` / ``observation_space``, ``unwrapped.model`` / ``unwrapped.data`` |
    | ``map_global_state_to_local_observations(state)`` | ``{agent: obs}`` gathered from a ``state()`` |
    | ``map_local_observations_to_global_state(obs)`` | the ``state()`` the observations come from |
    | ``map_global_action_to_local_actions``, ``map_local_actions_to_global_action`` | the single-agent action ``[nu]`` split into the agents' and back |

    ## Version History
    - v0: initial release.
    """

    def __init__(
        self,
        scenario: str,
        agent_conf: str | None,
        agent_obsk: int | None = 1,
        agent_factorization: Mapping[str, Any] | None = None,
        local_categories: Sequence[Sequence[str]] | None = None,
        global_categories: Sequence[str] | None = None,
        render_mode: str | None = None,
        max_cycles: int | None = None,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}"
            )
        render_kwargs = {k: kwargs.pop(k) for k in RENDER_KWARGS if k in kwargs}
        args = TaskArgs(
            scenario,
            agent_conf,
            agent_obsk,
            agent_factorization,
            local_categories,
            global_categories,
            max_cycles,
            kwargs,
        )
        EzPickle.__init__(self, render_mode=render_mode, **render_kwargs, **args.keywords())
        task = compile_task(args)
        adopt(self, task)
        self.scenario = task.scenario
        self.agent_conf = agent_conf
        self.agent_obsk = agent_obsk
        self.robot = task.robot
        self.params = task.params
        self.model = task.model
        self.render_mode = render_mode
        self.agents: list[str] = []
        self.local_categories = task.local_categories

        self._state_index = task.state_index
        self._obs_index = task.obs_index
        self._obs_slices = task.obs_slices
        self._ctrl_from_flat = task.ctrl_from_flat
        self._act_dims = task.act_dims
        self._act_shapes = [(d,) for d in task.act_dims]
        # The step's fast path compares each action's (shape, dtype kind) with these, and fills
        # the agents' dicts from these templates (``dict.copy`` is cheaper than building one).
        self._float_actions = [((d,), "f") for d in task.act_dims]
        self._all_agents = tuple(self.possible_agents)
        self._flags = {flag: dict.fromkeys(self.possible_agents, flag) for flag in (False, True)}
        self._sim = BatchSimulator(self.model, 1, self.robot.frame_skip, task.rne_post_constraint)
        self._core = StepCore(task, self._sim)

        self.metadata = {
            "name": f"mamujoco_pz_{self.scenario}_{agent_conf}",
            "render_modes": list(RENDER_MODES),
            "is_parallelizable": True,
            "render_fps": int(round(1.0 / self._sim.dt)),
        }
        self._render_kwargs = render_kwargs
        self._renderer = None
        self._rng, self._seed = seeding.np_random(None)
        self._single_agent_view = SingleAgentView(self)

    @property
    def single_agent_env(self) -> SingleAgentView:
        """``mamujoco_v1``'s single-agent env: here a read-only view of this env's simulation
        (global spaces, ``model``, ``data``), see :class:`SingleAgentView`."""
        return self._single_agent_view

    # -- PettingZoo API ------------------------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self._rng, self._seed = seeding.np_random(seed)
        self._core.reset(_COPY_0, (self._rng,))
        self.agents = self.possible_agents[:]
        info = {k: float(v[0]) for k, v in self._core.reset_infos().items()}
        info["unstable"] = False
        if self.render_mode == "human":
            self.render()
        return self._observations(), {a: info for a in self.agents}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        step = self._core.step_one(self._ctrl(actions))
        terminated, truncated = step.terminated, step.truncated
        info = step.infos
        info["unstable"] = step.unstable
        agents = self._all_agents  # step() only runs with every agent live (see _ctrl)
        flat = step.features.take(self._obs_index)  # [1, F]: flat indices are row 0's
        out = (
            dict(zip(agents, map(flat.__getitem__, self._obs_slices))),
            dict.fromkeys(agents, step.reward),
            self._flags[terminated].copy(),
            self._flags[truncated].copy(),
            dict.fromkeys(agents, info),
        )
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return out

    def state(self) -> np.ndarray:
        return self._core.features[0, self._state_index]

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self._renderer is None:
            from mamujoco_pz.rendering import make_renderer

            self._renderer = make_renderer(self.model, self._sim.datas[0], self._render_kwargs)
        return self._renderer.render(self.render_mode)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- internals -----------------------------------------------------------------------------

    def _observations(self) -> dict[str, np.ndarray]:
        flat = self._core.features.take(self._obs_index)
        return dict(zip(self.agents, map(flat.__getitem__, self._obs_slices)))

    def _ctrl(self, actions: Mapping[str, Any]) -> np.ndarray:
        """Validate the agents' actions and assemble ``ctrl[1, nu]`` (a new array).

        The fast path handles well-formed arrays with a few cheap checks; anything else goes
        through :meth:`_ctrl_checked`, which accepts other array-likes or raises a precise error.
        """
        agents = self.agents
        try:
            if not agents or len(actions) != len(agents):
                raise KeyError
            parts = list(map(actions.__getitem__, agents))
            # Real-valued arrays of the right shapes (anything else: the checked path).
            if (
                list(map(_SHAPE_KIND, parts)) != self._float_actions
                and [a.shape if a.dtype.kind in "fiu" else None for a in parts] != self._act_shapes
            ):
                raise KeyError
            flat = np.concatenate(parts, dtype=np.float64)
        except (AttributeError, IndexError, KeyError, TypeError, ValueError):
            return self._ctrl_checked(actions)
        # NaN or inf anywhere makes the sum non-finite (so may huge values: the checked path
        # then decides).
        if not math.isfinite(sum(flat.tolist())):
            return self._ctrl_checked(actions)
        if self._ctrl_from_flat is not None:
            flat = flat[self._ctrl_from_flat]
        return flat[None]

    def _ctrl_checked(self, actions: Mapping[str, Any]) -> np.ndarray:
        """The slow path of :meth:`_ctrl`: full validation with messages naming the problem."""
        if not self.agents:
            raise ValueError(
                "step() called before reset() or after the episode ended; call reset() first"
            )
        if not isinstance(actions, Mapping):
            raise ValueError(
                f"actions must be a dict {{agent: array}}, got {type(actions).__name__}"
            )
        if len(actions) != len(self.agents) or any(a not in actions for a in self.agents):
            missing = [a for a in self.agents if a not in actions]
            unknown = [a for a in actions if a not in self.agents]
            raise ValueError(
                f"actions must give exactly one action per live agent {self.agents}; "
                f"missing: {missing}, unknown: {unknown}"
            )
        parts = []
        for agent, shape in zip(self.agents, self._act_shapes):
            a = np.asarray(actions[agent])
            if a.dtype.kind not in "fiu":
                raise ValueError(
                    f"action of {agent} must be a real-valued array, got dtype {a.dtype}"
                )
            if a.shape != shape:
                raise ValueError(f"action of {agent} must have shape {shape}, got {a.shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"action of {agent} contains NaN or inf: {a}")
            parts.append(a.astype(np.float64))
        flat = np.concatenate(parts)
        if self._ctrl_from_flat is not None:
            flat = flat[self._ctrl_from_flat]
        return flat[None]

    # -- conversions (the names of mamujoco_v1, so code written for it keeps working) ---------

    def map_global_action_to_local_actions(self, action: np.ndarray) -> dict[str, np.ndarray]:
        """Split a single-agent action ``[nu]`` into the agents' actions."""
        action = np.asarray(action)
        if action.shape != (self.model.nu,):
            raise ValueError(
                f"global action must have shape ({self.model.nu},), got {action.shape}"
            )
        flat = action if self._ctrl_from_flat is None else action[np.argsort(self._ctrl_from_flat)]
        bounds = np.cumsum([0, *self._act_dims])
        return {a: flat[i:j] for a, i, j in zip(self.possible_agents, bounds[:-1], bounds[1:])}

    def map_local_actions_to_global_action(self, actions: Mapping[str, Any]) -> np.ndarray:
        """Assemble the agents' actions into the single-agent action ``[nu]`` (validated)."""
        saved, self.agents = self.agents, self.possible_agents
        try:
            return self._ctrl(actions)[0]  # a new array
        finally:
            self.agents = saved

    def map_global_state_to_local_observations(self, state: Any) -> dict[str, np.ndarray]:
        """The agents' observations gathered from a global state (a ``state()``, the v5
        observation): ``{agent: state[agent's observation indices]}``.

        Raises:
            ValueError: when ``state`` is not of shape ``(state_dim,)`` (or ``(..., state_dim)``),
                or an agent observes entries that are not part of the state (e.g. a category
                the v5 observation leaves out), which cannot be computed from it.
        """
        return self.task.local_observations_from_state(state)

    def map_local_observations_to_global_state(self, observations: Mapping[str, Any]) -> np.ndarray:
        """The global state (``state()``) assembled from the agents' observations.

        Raises:
            ValueError: when an observation is missing or misshapen, an entry of the state is in
                no agent's observation, two observations give an entry different values, or an
                agent observes entries that are not part of the state.
        """
        return self.task.state_from_local_observations(observations)

    def __repr__(self) -> str:
        return (
            f"MaMuJoCoEnv({self.scenario!r}, {self.agent_conf!r}, agent_obsk={self.agent_obsk!r})"
        )


class SingleAgentView:
    """``env.single_agent_env``: a read-only view of a :class:`MaMuJoCoEnv`'s simulation as the
    single-agent robot, where ``mamujoco_v1`` keeps the Gymnasium v5 env it wraps.

    This is not a Gymnasium env and not a second simulation (it has no ``reset`` or ``step``):
    it exposes what code written for ``mamujoco_v1`` reads from ``single_agent_env``:

    - ``action_space``: the ``Box`` of every actuator in actuator order (``ctrlrange``,
      float32), the space of :meth:`MaMuJoCoEnv.map_local_actions_to_global_action`;
    - ``observation_space``: the env's ``state_space`` (the v5 observation, ``state()``);
    - ``unwrapped``: the view itself, so ``single_agent_env.unwrapped.data`` works;
    - ``model``, ``data``: the env's own ``MjModel`` and ``MjData``. They are live: reading
      ``data`` reads the simulation the agents act in, and writing to it changes that simulation
      (as it does in ``mamujoco_v1``; here ``state()`` and the observations follow at the next
      ``step`` or ``reset``).
    """

    __slots__ = ("_env",)

    def __init__(self, env: MaMuJoCoEnv) -> None:
        self._env = env

    @property
    def action_space(self) -> gymnasium.spaces.Box:
        return self._env.task.global_action_space

    @property
    def observation_space(self) -> gymnasium.spaces.Box:
        return self._env.state_space

    @property
    def unwrapped(self) -> SingleAgentView:
        return self

    @property
    def model(self) -> mujoco.MjModel:
        return self._env.model

    @property
    def data(self) -> mujoco.MjData:
        return self._env._sim.datas[0]

    def __repr__(self) -> str:
        return f"SingleAgentView({self._env!r})"


parallel_env = MaMuJoCoEnv
"""Build a Multi-Agent MuJoCo ParallelEnv: the arguments of ``mamujoco_v1.parallel_env``."""
