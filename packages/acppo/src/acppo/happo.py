"""HAPPO (Kuba et al., 2022): sequential PPO updates of heterogeneous agents.

Each iteration draws an agent order ``i_1..i_n`` (a fresh permutation; ``--agent-order fixed``
for 0..n-1). The centralised critic ``V(s)`` is updated as in MAPPO and gives one team advantage
``A``. Agents are then updated one after the other; agent ``i_m`` maximises

    E[ min(r_m M, clip(r_m, 1 - eps, 1 + eps) M) ],   M = (prod_{k < m} r_{i_k}) * A,

where ``r`` is an agent's ratio ``pi_new(a | o) / pi_old(a | o)`` and the factor
``prod_{k < m} r_{i_k}`` is that of the agents already updated in this iteration, computed after
their updates and not clipped (a constant for agent ``i_m``'s loss), as HARL does. Actors are
separate networks with their own optimizers (:class:`acppo.ppo.PerAgentActors`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import torch

from acppo.algorithm import gradient_step, minibatches
from acppo.ippo import TASK_DEFAULTS, baseline_presets
from acppo.ppo import BaselineConfig, PPOAlgorithm, clipped_surrogate, ratio_metrics
from acppo.storage import Batch

__all__ = ["HAPPO", "PRESETS", "TASK_DEFAULTS", "HAPPOConfig", "update_factor"]


@dataclass
class HAPPOConfig(BaselineConfig):
    """A HAPPO run."""

    ALGOS: ClassVar[tuple[str, ...]] = ("happo",)

    algo: Literal["happo"] = "happo"
    """happo."""
    shared: bool = False
    """HAPPO's agents are heterogeneous (separate actors); sharing is not supported."""

    def validate(self) -> HAPPOConfig:
        super().validate()
        if self.shared:
            raise ValueError(f"shared must be False for {self.algo} (sequential updates)")
        return self


@torch.no_grad()
def update_factor(
    factor: torch.Tensor, new_log_prob: torch.Tensor, old_log_prob: torch.Tensor
) -> torch.Tensor:
    """The factor after one more agent's update: ``factor * exp(new - old)`` (not clipped)."""
    return factor * torch.exp(new_log_prob - old_log_prob)


class HAPPO(PPOAlgorithm):
    """Sequential clipped updates with the product of earlier agents' ratios (module docs)."""

    centralised_critic = True
    per_agent_actors = True

    def policy_update(
        self,
        batch: Batch,
        advantages: torch.Tensor,
        order: torch.Tensor,
        generator: torch.Generator,
    ) -> dict:
        cfg = self.cfg
        factor = torch.ones(len(batch))
        self.last_factors: list[torch.Tensor] = []  # factor each agent saw (tests, metrics)
        ratios = []
        for i in order.tolist():
            self.last_factors.append(factor)
            actor, opt = self.actor[i], self.actor_opts[i]
            old = batch.log_probs[:, i]
            for _ in range(cfg.ppo_epochs):
                for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                    log_prob, entropy = self.agent_log_prob_entropy(
                        i, batch.obs[idx], batch.actions[idx]
                    )
                    ratio = torch.exp(log_prob - old[idx])
                    surrogate = clipped_surrogate(ratio, advantages[idx, i], cfg.clip_eps)
                    policy_loss = -(factor[idx] * surrogate).mean()
                    loss = policy_loss - cfg.entropy_coef * entropy.mean()
                    gradient_step(opt, actor, loss, cfg.max_grad_norm)
            with torch.no_grad():
                new, _ = self.agent_log_prob_entropy(i, batch.obs, batch.actions)
            ratios.append(torch.exp(new - old))
            factor = update_factor(factor, new, old)
        return {
            "losses/policy_loss": policy_loss.item(),
            "losses/entropy": entropy.mean().item(),
            "charts/factor_mean": float(factor.mean()),
            "charts/factor_max": float(factor.max()),
            **ratio_metrics(torch.stack(ratios, -1), cfg.clip_eps),
        }


PRESETS = baseline_presets(HAPPOConfig)
