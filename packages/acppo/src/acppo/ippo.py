"""IPPO (de Witt et al., 2020): PPO per agent with local critics ``V_i(o_i)``.

The update is MAPPO's (clipped surrogate of every agent at once, value normalisation, Huber value
loss, value clipping, GAE with time-limit bootstrapping) with the centralised critic replaced by
local ones on each agent's observation, trained on the team return. Parameter sharing (one actor
and one critic with a one-hot agent id) is the default and optional (``--shared False``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from acppo.ppo import BaselineConfig, PPOAlgorithm, baseline_presets

__all__ = ["IPPO", "PRESETS", "IPPOConfig"]


@dataclass
class IPPOConfig(BaselineConfig):
    """An IPPO run."""

    algo: Literal["ippo"] = "ippo"
    """ippo."""


PRESETS = baseline_presets(IPPOConfig)


class IPPO(PPOAlgorithm):
    """PPO with local critics (see the module docstring)."""

    config_class = IPPOConfig
    presets = PRESETS
    centralised_critic = False
