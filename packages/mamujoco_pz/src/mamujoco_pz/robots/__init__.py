"""The robot tables of the suite, looked up by scenario name.

Each robot lives in its own module, which exposes either ``ROBOT`` (a fixed model) or
``robot(agent_conf)`` (a model generated for the partition, e.g. ManyAgentSwimmer ``10x2``).
"""

from __future__ import annotations

import importlib

from mamujoco_pz.robots.base import Robot

_MODULES = {
    "Ant": "ant",
    "HalfCheetah": "half_cheetah",
    "Hopper": "hopper",
    "Humanoid": "humanoid",
    "HumanoidStandup": "humanoid_standup",
    "Pusher": "pusher",
    "Reacher": "reacher",
    "Swimmer": "swimmer",
    "Walker2d": "walker2d",
    "ManyAgentSwimmer": "many_agent_swimmer",
    "ManyAgentAnt": "many_agent_ant",
    "CoupledHalfCheetah": "coupled_half_cheetah",
}

ALIASES = {
    "ManySegmentSwimmer": "ManyAgentSwimmer",
    "ManySegmentAnt": "ManyAgentAnt",
    "Walker2D": "Walker2d",
}
"""Other spellings accepted for a scenario (Gymnasium-Robotics' names among them)."""

SCENARIOS: tuple[str, ...] = tuple(_MODULES)
"""Every scenario of the suite."""

GENERATED = ("ManyAgentSwimmer", "ManyAgentAnt")
"""Scenarios whose model is generated for the partition ``NxM`` (N agents, M segments each)."""


def canonical_scenario(scenario: str) -> str:
    """The suite's name for ``scenario``, or a ValueError listing the valid ones."""
    name = ALIASES.get(scenario, scenario)
    if name not in _MODULES:
        valid = ", ".join(SCENARIOS)
        aliases = ", ".join(f"{a} (= {b})" for a, b in ALIASES.items())
        raise ValueError(
            f"unknown scenario {scenario!r}; valid scenarios: {valid}; aliases: {aliases}"
        )
    return name


def get_robot(scenario: str, agent_conf: str | None = None) -> Robot:
    """The robot table for ``scenario`` (built for ``agent_conf`` where the model depends on it)."""
    name = canonical_scenario(scenario)
    module = importlib.import_module(f"mamujoco_pz.robots.{_MODULES[name]}")
    if hasattr(module, "robot"):
        return module.robot(agent_conf)
    return module.ROBOT


__all__ = ["ALIASES", "GENERATED", "SCENARIOS", "Robot", "canonical_scenario", "get_robot"]
