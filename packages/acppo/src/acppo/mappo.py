"""MAPPO (Yu et al., 2021): PPO with a centralised critic ``V(s)`` on the global state.

Per iteration: the critic regresses onto the normalised team return (running value normalisation,
Huber loss with delta 10, value clipping), then every agent's clipped surrogate on the shared GAE
advantage (time-limit bootstrapping: truncation is not termination) is minimised together, with an
entropy bonus. Parameter sharing with a one-hot agent id is the default (``--shared False`` gives
each agent its own actor, updated together).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from acppo.ippo import TASK_DEFAULTS, baseline_presets
from acppo.ppo import BaselineConfig, PPOAlgorithm

__all__ = ["MAPPO", "PRESETS", "TASK_DEFAULTS", "MAPPOConfig"]


@dataclass
class MAPPOConfig(BaselineConfig):
    """A MAPPO run."""

    ALGOS: ClassVar[tuple[str, ...]] = ("mappo",)

    algo: Literal["mappo"] = "mappo"
    """mappo."""


class MAPPO(PPOAlgorithm):
    """PPO with a centralised critic (see the module docstring)."""

    centralised_critic = True


PRESETS = baseline_presets(MAPPOConfig)
