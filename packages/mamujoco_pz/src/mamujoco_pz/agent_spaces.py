"""The per-agent space lookup shared by every env of the suite (ParallelEnvs and vector envs)."""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium


class AgentSpaces:
    """``observation_space(agent)`` / ``action_space(agent)`` from the ``observation_spaces`` /
    ``action_spaces`` dicts, built once (so every call returns the same object, as PettingZoo
    asks). In a vector env they are the spaces of one copy."""

    possible_agents: list[str]
    observation_spaces: Mapping[str, gymnasium.spaces.Box]
    action_spaces: Mapping[str, gymnasium.spaces.Box]

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The observation space of ``agent``."""
        return self._space(self.observation_spaces, agent)

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The action space of ``agent``."""
        return self._space(self.action_spaces, agent)

    def _space(
        self, spaces: Mapping[str, gymnasium.spaces.Box], agent: str
    ) -> gymnasium.spaces.Box:
        try:
            return spaces[agent]
        except KeyError:
            raise KeyError(
                f"unknown agent {agent!r}; possible agents are {self.possible_agents}"
            ) from None
