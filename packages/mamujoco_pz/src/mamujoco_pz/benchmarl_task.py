"""BenchMARL tasks for every mamujoco_pz scenario and partition (needs ``benchmarl``).

BenchMARL is extended with a :class:`benchmarl.environments.TaskClass` that builds a TorchRL env,
and a :class:`benchmarl.environments.Task` enum that lists the tasks. Ours builds the env through
TorchRL's ``PettingZooWrapper`` with the state, and groups the agents by their spaces: agents
whose observation and action sizes agree share a group (``agent`` when all agree, as in
HalfCheetah 2x3; ``obs9_act1`` and ``obs8_act1`` for HalfCheetah 6x1), since TorchRL stacks a
group's tensors and cannot stack different sizes. See docs/integrations.md::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from mamujoco_pz.benchmarl_task import MaMuJoCoTask, mamujoco_task

    task = mamujoco_task("HalfCheetah", "6x1", max_cycles=1000)  # or MaMuJoCoTask.HALFCHEETAH_6X1.get_task()
    Experiment(task, MappoConfig.get_from_yaml(), MlpConfig.get_from_yaml(), MlpConfig.get_from_yaml(),
               seed=0, config=ExperimentConfig.get_from_yaml()).run()
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from benchmarl.environments import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import DoubleToFloat, EnvBase, PettingZooWrapper, Transform

from mamujoco_pz.mamujoco import parallel_env
from mamujoco_pz.registration import TASKS

__all__ = ["MaMuJoCoClass", "MaMuJoCoTask", "group_by_spaces", "mamujoco_task", "task_name"]


def group_by_spaces(env) -> dict[str, list[str]]:
    """Agents with equal observation and action sizes in one group, in agent order."""
    groups: dict[str, list[str]] = {}
    for agent in env.possible_agents:
        obs, act = env.observation_space(agent).shape[0], env.action_space(agent).shape[0]
        groups.setdefault(f"obs{obs}_act{act}", []).append(agent)
    if len(groups) == 1:
        return {"agent": list(env.possible_agents)}
    return groups


class MaMuJoCoClass(TaskClass):
    """A mamujoco_pz task for BenchMARL; ``config`` holds ``scenario``, ``agent_conf`` and any
    other :func:`mamujoco_pz.parallel_env` argument (``agent_obsk``, ``max_cycles``, ...)."""

    def _env_kwargs(self) -> dict[str, Any]:
        kwargs = copy.deepcopy(self.config)
        kwargs.setdefault("render_mode", "rgb_array")
        return kwargs

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        kwargs = self._env_kwargs()

        def make() -> EnvBase:
            env = parallel_env(**kwargs)
            return PettingZooWrapper(
                env,
                return_state=True,
                group_map=group_by_spaces(env),
                seed=seed,
                device=device,
            )

        return make

    def get_env_transforms(self, env: EnvBase) -> list[Transform]:
        # Our observations and state are float64, like Gymnasium's MuJoCo envs; the networks
        # are float32.
        return [DoubleToFloat()]

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return True

    def max_steps(self, env: EnvBase) -> int:
        return int(env._env.max_cycles)  # the wrapped ParallelEnv's episode length

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def _group_keys(self, env: EnvBase, keep: str) -> Composite:
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != keep:
                    del spec[group][key]
        if "state" in spec.keys():  # noqa: SIM118 (a Composite spec)
            del spec["state"]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._group_keys(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._group_keys(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        return "mamujoco_pz"


def task_name(scenario: str, agent_conf: str) -> str:
    """The enum name of a task: ``HALFCHEETAH_6X1``, ``HUMANOID_9_8``."""
    return f"{scenario}_{agent_conf.replace('|', '_')}".upper()


class _MaMuJoCoTasks(Task):
    @staticmethod
    def associated_class():
        return MaMuJoCoClass

    def get_task(self, config: dict[str, Any] | None = None) -> TaskClass:
        """The task with our defaults (no YAML file needed); ``config`` entries override them."""
        scenario, agent_conf = _ENUM_TASKS[self.name]
        return MaMuJoCoClass(
            name=self.name,
            config={"scenario": scenario, "agent_conf": agent_conf, **(config or {})},
        )


_ENUM_TASKS = {task_name(s, c): (s, c) for s, c in TASKS}
MaMuJoCoTask = _MaMuJoCoTasks("MaMuJoCoTask", [(name, None) for name in _ENUM_TASKS])
"""Every registered task: ``MaMuJoCoTask.HALFCHEETAH_6X1.get_task({"max_cycles": 100})``."""


def mamujoco_task(scenario: str, agent_conf: str | None, **env_kwargs: Any) -> MaMuJoCoClass:
    """Any scenario and partition (also ones not registered, e.g. ManyAgentSwimmer 6x2)."""
    name = task_name(scenario, agent_conf or "joint")
    return MaMuJoCoClass(
        name=name, config={"scenario": scenario, "agent_conf": agent_conf, **env_kwargs}
    )
