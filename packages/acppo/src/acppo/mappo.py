"""MAPPO (Yu et al., 2021): PPO with a centralised critic ``V(s)`` on the global state.

Per iteration: the critic regresses onto the normalised team return (running value normalisation,
Huber loss with delta 10, value clipping), then every agent's clipped surrogate on the shared GAE
advantage (time-limit bootstrapping: truncation is not termination) is minimised together, with an
entropy bonus. Parameter sharing with a one-hot agent id is the default (``--shared False`` gives
each agent its own actor, updated together).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from acppo.ppo import BaselineConfig, PPOAlgorithm, baseline_presets

__all__ = ["MAPPO", "PRESETS", "MAPPOConfig"]


@dataclass
class MAPPOConfig(BaselineConfig):
    """A MAPPO run."""

    algo: Literal["mappo"] = "mappo"
    """mappo."""


PRESETS = baseline_presets(MAPPOConfig)


class MAPPO(PPOAlgorithm):
    """PPO with a centralised critic (see the module docstring)."""

    config_class = MAPPOConfig
    presets = PRESETS
    centralised_critic = True
