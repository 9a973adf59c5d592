"""HAPPO (Kuba et al., 2022): sequential PPO updates of heterogeneous agents.

Each iteration draws an agent order ``i_1..i_n`` (a fresh permutation; ``--agent-order fixed``
for 0..n-1). The centralised critic ``V(s)`` is updated as in MAPPO and gives one team advantage
``A``. Agents are then updated one after the other; agent ``i_m`` maximises

    E[ min(r_m M, clip(r_m, 1 - eps, 1 + eps) M) ],   M = (prod_{k < m} r_{i_k}) * A,

where ``r`` is an agent's ratio ``pi_new(a | o) / pi_old(a | o)`` and the factor
``prod_{k < m} r_{i_k}`` is that of the agents already updated in this iteration, computed after
their updates and not clipped (a constant for agent ``i_m``'s loss), as HARL does. Actors are
separate networks with their own optimizers (:class:`acppo.networks.PerAgentActors`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch

from acppo.config import OnPolicyConfig
from acppo.policy import ppo_epochs, ratio_metrics
from acppo.ppo import BaselineConfig, PPOAlgorithm, baseline_presets
from acppo.storage import Batch

__all__ = ["HAPPO", "PRESETS", "HAPPOConfig", "check_heterogeneous", "update_factor"]


def check_heterogeneous(cfg: OnPolicyConfig) -> None:
    """Sequential updates need one actor per agent: ValueError if ``cfg.shared``."""
    if getattr(cfg, "shared", False):
        raise ValueError(f"shared must be False for {cfg.algo} (sequential updates)")


@dataclass
class HAPPOConfig(BaselineConfig):
    """A HAPPO run."""

    algo: Literal["happo"] = "happo"
    """happo."""
    shared: bool = False
    """HAPPO's agents are heterogeneous (separate actors); sharing is not supported."""

    def validate(self) -> HAPPOConfig:
        super().validate()
        check_heterogeneous(self)
        return self


PRESETS = baseline_presets(HAPPOConfig)


@torch.no_grad()
def update_factor(
    factor: torch.Tensor, new_log_prob: torch.Tensor, old_log_prob: torch.Tensor
) -> torch.Tensor:
    """The factor after one more agent's update: ``factor * exp(new - old)`` (not clipped)."""
    return factor * torch.exp(new_log_prob - old_log_prob)


class HAPPO(PPOAlgorithm):
    """Sequential clipped updates with the product of earlier agents' ratios (module docs)."""

    config_class = HAPPOConfig
    presets = PRESETS
    centralised_critic = True
    per_agent_actors = True

    def policy_update(
        self,
        batch: Batch,
        advantages: torch.Tensor,
        order: torch.Tensor,
        generator: torch.Generator,
    ) -> dict:
        metrics, _ = self.sequential_update(batch, advantages, order, generator)
        return metrics

    def sequential_update(
        self,
        batch: Batch,
        advantages: torch.Tensor,
        order: torch.Tensor,
        generator: torch.Generator,
    ) -> tuple[dict, list[torch.Tensor]]:
        """Update the agents one after the other in ``order``, each with the factor of those
        updated before it; returns the metrics and the factor each agent saw, in order."""
        factor = torch.ones(len(batch))
        seen, infos, ratios = [], [], []
        for i in order.tolist():
            seen.append(factor)
            old = batch.log_probs[:, i]
            info = self.agent_step(i, batch, advantages[:, i], factor, generator)
            infos.append({"agent": i, **info})
            with torch.no_grad():
                new, _ = self.agent_log_prob_entropy(i, batch.obs, batch.actions)
            ratios.append(torch.exp(new - old))
            factor = update_factor(factor, new, old)
        metrics = {
            **self.step_metrics(infos, torch.stack(ratios, -1)),
            "charts/factor_mean": float(factor.mean()),
            "charts/factor_max": float(factor.max()),
        }
        return metrics, seen

    def agent_step(
        self,
        i: int,
        batch: Batch,
        advantages: torch.Tensor,
        factor: torch.Tensor,
        generator: torch.Generator,
    ) -> dict:
        """Agent ``i``'s PPO epochs on ``factor * clipped surrogate``."""
        last = ppo_epochs(
            self.cfg,
            len(batch),
            generator,
            lambda idx: self.agent_log_prob_entropy(i, batch.obs[idx], batch.actions[idx]),
            batch.log_probs[:, i],
            advantages,
            self.actor_opts[i],
            self.actor[i],
            weights=factor,
        )
        return {"policy_loss": last.policy_loss, "entropy": last.entropy}

    def step_metrics(self, infos: list[dict], ratios: torch.Tensor) -> dict:
        """Metrics of an iteration's agent steps (the last agent's losses)."""
        return {
            "losses/policy_loss": infos[-1]["policy_loss"].item(),
            "losses/entropy": infos[-1]["entropy"].mean().item(),
            **ratio_metrics(ratios, self.cfg.clip_eps),
        }
