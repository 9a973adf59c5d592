"""The vector env: N copies of one Multi-Agent MuJoCo task, stepped on C threads, as arrays.

This is the ``num_envs > 1`` view of the simulator core (the PettingZoo ``ParallelEnv`` is the
``num_envs == 1`` view): the same compiled task, the same feature gathers, the same batched
reward and termination rules, with the physics stepped by :class:`mujoco.batch.Batch`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding

from mamujoco_pz.agent_spaces import AgentSpaces
from mamujoco_pz.array_api import padding_mask, split_actions
from mamujoco_pz.core import StepCore
from mamujoco_pz.simulator import ThreadedSimulator
from mamujoco_pz.task import TaskArgs, adopt, compile_task


class MaMuJoCoVectorEnv(AgentSpaces):
    """``num_envs`` copies of a Multi-Agent MuJoCo task, stepped together.

    ## Arrays in and out
    | what | shape |
    |------|-------|
    | observations | ``{agent: [num_envs, obs_dim_agent]}`` (padded: :meth:`pad_observations`) |
    | actions | ``{agent: [num_envs, act_dim_agent]}``, or one ``[num_envs, n_agents, max_act_dim]`` array (entries past an agent's ``act_dim`` are ignored) |
    | state | ``state()``: ``[num_envs, state_dim]`` (the Gymnasium v5 observation) |
    | rewards, terminated, truncated | ``[num_envs]`` (the team reward; flags shared by all agents) |
    | infos | ``{name: [num_envs]}``: reward parts, other v5 infos, ``unstable`` |

    ## Auto-reset (Gymnasium's ``SAME_STEP`` mode, with its ``final_obs`` / ``_final_obs`` names)
    When a copy's episode ends in ``step``, that copy is reset within the same call: the
    returned observations (and ``state()``) of that copy are the first of its next episode, while
    its reward, flags and infos are those of the step that ended the episode. The last
    observations of the ended episode are in ``infos["final_obs"]`` (``{agent:
    [num_envs, obs_dim]}``) and ``infos["final_state"]`` (``[num_envs, state_dim]``), valid where
    ``infos["_final_obs"]`` is True; ``infos["episode_return"]`` and ``infos["episode_length"]``
    hold the ended episodes' team return and length there. These keys are present only in a step
    where some copy ended.

    ## Seeding
    ``reset(seed=s)`` seeds copy ``i`` with ``s + i``: copy ``i`` then follows exactly the
    episodes of a :class:`~mamujoco_pz.mamujoco.MaMuJoCoEnv` reset with ``seed=s + i`` and
    reset without a seed after each episode. Results do not depend on ``num_threads``.

    ## Unstable copies
    A copy whose simulation goes unstable (MuJoCo resets it with a warning, or its state is not
    finite) is truncated with ``infos["unstable"]`` True for it and auto-reset; the other copies
    are unaffected.

    ## ``mamujoco_v1`` names
    ``agent_action_partitions`` (each agent's joints, in action order) as on the ParallelEnv;
    :meth:`map_global_state_to_local_observations` and
    :meth:`map_local_observations_to_global_state` map batches (``[num_envs, ...]``).

    Args:
        scenario, agent_conf, agent_obsk, **kwargs: As :class:`~mamujoco_pz.mamujoco.MaMuJoCoEnv`
            (the others by keyword: :class:`~mamujoco_pz.task.TaskArgs`; ``max_episode_steps``
            included; rendering options are not accepted).
        num_envs: Number of copies (>= 1).
        num_threads: Threads stepping the physics (>= 1; the calling thread included).
    """

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(
        self,
        scenario: str,
        agent_conf: str | None,
        agent_obsk: int | None = 1,
        *,
        num_envs: int = 8,
        num_threads: int = 1,
        **kwargs: Any,
    ) -> None:
        for name, value in (("num_envs", num_envs), ("num_threads", num_threads)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        num_envs, num_threads = int(num_envs), int(num_threads)
        task = compile_task(TaskArgs.of(scenario, agent_conf, agent_obsk, **kwargs))
        adopt(self, task)
        self.num_envs = num_envs
        self.num_threads = num_threads
        self.agents = self.possible_agents
        self.obs_dims = [task.observation_spaces[a].shape[0] for a in self.possible_agents]
        self.act_dims = list(task.act_dims)
        n, d_obs = len(self.possible_agents), max(self.obs_dims)
        self.obs_mask = padding_mask(self.obs_dims)
        """``[n_agents, max_obs_dim]``: which entries of a padded observation are real."""
        self.act_mask = padding_mask(self.act_dims)
        """``[n_agents, max_act_dim]``: which entries of a padded action are used."""
        self._padded_obs_index = np.flatnonzero(self.obs_mask.reshape(-1))
        # Padded actions [num_envs, n_agents * max_act_dim] -> ctrl: one gather (the real
        # entries in agent order, then the task's actuator order).
        ctrl_index = np.flatnonzero(self.act_mask.reshape(-1))
        if self.task.ctrl_from_flat is not None:
            ctrl_index = ctrl_index[self.task.ctrl_from_flat]
        self._ctrl_index = ctrl_index
        self._padded_act_shape = (self.num_envs, n, max(self.act_dims))
        self._obs_shape = (n, d_obs)

        self._sim = ThreadedSimulator(
            task.model,
            num_envs,
            task.robot.frame_skip,
            task.rne_post_constraint,
            num_threads=num_threads,
            observed=task.layout.raw_fields,
        )
        self._core = StepCore(task, self._sim)
        self._core.features = self._core.build_features()
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._returns = np.zeros(num_envs)
        self._needs_reset = True

    # -- API ------------------------------------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Reset every copy; ``seed=s`` seeds copy ``i`` with ``s + i``."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be an int >= 0 or None, got {seed!r}")
            self._rngs = [seeding.np_random(int(seed) + i)[0] for i in range(self.num_envs)]
        self._core.reset(np.arange(self.num_envs), self._rngs)
        self._returns[:] = 0.0
        self._needs_reset = False
        infos = {k: np.asarray(v, dtype=np.float64) for k, v in self._core.reset_infos().items()}
        infos["unstable"] = np.zeros(self.num_envs, dtype=bool)
        return self._observations(self._core.features), infos

    def step(
        self, actions: Mapping[str, Any] | np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every copy; see the class docstring for shapes and the auto-reset convention."""
        if self._needs_reset:
            raise ValueError("step() called before reset(); call reset() first")
        core = self._core
        step = core.step(self._ctrl(actions))
        self._returns += step.reward
        infos: dict[str, Any] = {k: np.array(v, dtype=np.float64) for k, v in step.infos.items()}
        infos["unstable"] = step.unstable
        done = step.terminated | step.truncated
        if done.any():
            ids = np.flatnonzero(done)
            infos["_final_obs"] = done
            infos["final_obs"] = self._observations(step.features)
            infos["final_state"] = step.features[:, self.task.state_index]
            infos["episode_return"] = np.where(done, self._returns, 0.0)
            infos["episode_length"] = np.where(done, core.steps, 0)
            core.reset(ids, self._rngs)
            self._returns[ids] = 0.0
        obs = self._observations(core.features)
        return obs, step.reward, step.terminated, step.truncated, infos

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue exactly from here (for checkpoints): the copies'
        integration state rows (warm start included), random streams, step counters and the
        quantities the next step reads. Picklable."""
        core = self._core
        return {
            "num_envs": self.num_envs,
            **self._sim.save(),
            "rngs": [rng.bit_generator.state for rng in self._rngs],
            "steps": core.steps,
            "returns": self._returns.copy(),
            "features": core.features.copy(),
            "before": None if core.before is None else np.array(core.before, copy=True),
            "needs_reset": self._needs_reset,
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`get_state`'s result (same task and ``num_envs``)."""
        if state["num_envs"] != self.num_envs:
            raise ValueError(
                f"state is of {state['num_envs']} copies, this env has {self.num_envs}"
            )
        core = self._core
        self._sim.restore(state)
        for rng, rng_state in zip(self._rngs, state["rngs"]):
            rng.bit_generator.state = rng_state
        core.steps = state["steps"]
        self._returns[:] = state["returns"]
        core.features = np.array(state["features"], copy=True)
        core.before = state["before"]
        self._needs_reset = state["needs_reset"]

    def state(self) -> np.ndarray:
        """``[num_envs, state_dim]``: the Gymnasium v5 observation of every copy."""
        return self._core.features[:, self.task.state_index]

    def map_global_state_to_local_observations(self, state: Any) -> dict[str, np.ndarray]:
        """``{agent: [num_envs, obs_dim]}`` gathered from states ``[num_envs, state_dim]`` (as
        :meth:`MaMuJoCoEnv.map_global_state_to_local_observations
        <mamujoco_pz.mamujoco.MaMuJoCoEnv.map_global_state_to_local_observations>`)."""
        return self.task.local_observations_from_state(state)

    def map_local_observations_to_global_state(self, observations: Mapping[str, Any]) -> np.ndarray:
        """``[num_envs, state_dim]`` assembled from ``{agent: [num_envs, obs_dim]}`` (as
        :meth:`MaMuJoCoEnv.map_local_observations_to_global_state
        <mamujoco_pz.mamujoco.MaMuJoCoEnv.map_local_observations_to_global_state>`)."""
        return self.task.state_from_local_observations(observations)

    def pad_observations(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        """Stack observations as ``[num_envs, n_agents, max_obs_dim]``, zero past ``obs_mask``."""
        out = np.zeros((self.num_envs, *self._obs_shape))
        flat = np.concatenate([observations[a] for a in self.possible_agents], axis=1)
        out.reshape(self.num_envs, -1)[:, self._padded_obs_index] = flat
        return out

    def close(self) -> None:
        """Release the simulator (its threads stop when it is garbage-collected)."""
        self._sim = None  # type: ignore[assignment]

    # -- internals ------------------------------------------------------------------------------

    def _observations(self, features: np.ndarray) -> dict[str, np.ndarray]:
        flat = features[:, self.task.obs_index]
        return {a: flat[:, s] for a, s in zip(self.possible_agents, self.task.obs_slices)}

    def _ctrl(self, actions: Mapping[str, Any] | np.ndarray) -> np.ndarray:
        """Validate a batch of actions and assemble ``ctrl[num_envs, nu]``."""
        if (
            isinstance(actions, np.ndarray)
            and actions.shape == self._padded_act_shape
            and actions.dtype.kind == "f"
        ):
            # The trainers' form: one gather, no per-agent arrays. Invalid input takes the
            # general path below for its error message.
            flat = actions.reshape(self.num_envs, -1).take(self._ctrl_index, axis=1)
            # NaN or inf anywhere makes the sum non-finite (so may huge values: the general
            # path then decides).
            if math.isfinite(np.add.reduce(flat, axis=None)):
                # C order, float64: see the comment at the end.
                return np.ascontiguousarray(flat, dtype=np.float64)
        per_agent = split_actions(actions, self.possible_agents, self.act_dims, self.num_envs)
        flat = np.concatenate([per_agent[a] for a in self.possible_agents], axis=1)
        flat = flat.astype(np.float64, copy=False)
        if self.task.ctrl_from_flat is not None:
            flat = flat[:, self.task.ctrl_from_flat]
        # C order, as the ParallelEnv's: reductions over a row (the control cost) then round
        # the same way in both views.
        return np.ascontiguousarray(flat)

    def __repr__(self) -> str:
        t = self.task
        return (
            f"MaMuJoCoVectorEnv({t.scenario!r}, {t.agent_conf!r}, agent_obsk={t.agent_obsk!r}, "
            f"num_envs={self.num_envs}, num_threads={self.num_threads})"
        )


vector_env = MaMuJoCoVectorEnv
"""Build a :class:`MaMuJoCoVectorEnv` (the ``parallel_env`` arguments plus batch sizes)."""
