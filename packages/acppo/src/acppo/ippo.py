"""IPPO (de Witt et al., 2020): PPO per agent with local critics ``V_i(o_i)``.

The update is MAPPO's (clipped surrogate of every agent at once, value normalisation, Huber value
loss, value clipping, GAE with time-limit bootstrapping) with the centralised critic replaced by
local ones on each agent's observation, trained on the team return. Parameter sharing (one actor
and one critic with a one-hot agent id) is the default and optional (``--shared False``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, Literal

from acppo.config import TASK_DEFAULTS as ACPPO_TASK_DEFAULTS
from acppo.ppo import BaselineConfig, PPOAlgorithm

__all__ = ["IPPO", "PRESETS", "TASK_DEFAULTS", "IPPOConfig"]

TASK_DEFAULTS = ACPPO_TASK_DEFAULTS
"""The PPO baselines share ACPPO's per-task tuned defaults (the matrix game's batch layout, lr
and std), so a comparison on a task differs only in the algorithm."""


@dataclass
class IPPOConfig(BaselineConfig):
    """An IPPO run."""

    ALGOS: ClassVar[tuple[str, ...]] = ("ippo",)

    algo: Literal["ippo"] = "ippo"
    """ippo."""


class IPPO(PPOAlgorithm):
    """PPO with local critics (see the module docstring)."""

    centralised_critic = False


def baseline_presets(config_class: type[BaselineConfig], **algo_fields) -> dict:
    """``paper``: Tables 1-2 (actor lr 5e-6, 5 epochs, Adam, the common values); ``tuned``: the
    same values as ACPPO's tuned preset (8 envs x 250 steps, 4 mini-batches, tanh, actor lr 5e-4,
    10 epochs) with Adam, so that the comparison differs only in the algorithm.

    Measured (HalfCheetah 2x3, 100k steps, seed 1, deterministic return of 8 episodes from -0.2):
    with 5 epochs MAPPO 67, IPPO 14, HAPPO 170; with 10 epochs MAPPO 2022, IPPO 1114."""
    paper = config_class(actor_lr=5e-6, ppo_epochs=5, optimizer="adam", **algo_fields)
    tuned = dataclasses.replace(
        paper,
        actor_lr=5e-4,
        critic_lr=5e-3,
        ppo_epochs=10,
        num_minibatches=4,
        num_envs=8,
        rollout_length=250,
        activation="tanh",
    )
    return {"paper": paper, "tuned": tuned}


PRESETS = baseline_presets(IPPOConfig)
