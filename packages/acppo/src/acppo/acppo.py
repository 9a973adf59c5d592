"""ACPPO: the update of Algorithm 1, on padded per-agent tensors.

Shapes: observations ``[B, A, obs_dim]`` and actions ``[B, A, act_dim]`` (padded to the largest
agent, with ``act_mask`` marking the real action entries), per-agent scalars ``[B, A]``. One
iteration (``ACPPO.update``):

1. target advantage network <- current one (Algorithm 1, line 4);
2. the advantage network regresses onto the advantage estimate (eq. 18);
3. per sample and agent, ``delta_k = A_k(o_k, a_k) - A_k^target(o_k, a_k)``, and the coefficient
   ``alpha`` over this iteration's agent order (eq. 19 with eq. 15 or eq. 20, in
   :mod:`acppo.coefficient`), a constant for the policy loss;
4. the PPO clip loss on ``alpha * A`` (eq. 21) with an entropy bonus;
5. the critic ``V_i(o_i)`` regresses onto the team return (eq. 22).

Interpretations are listed in ``docs/algorithms/acppo.md``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Literal

import torch

from acppo.algorithm import Algorithm, EnvSpec, gradient_step, make_optimizer, minibatches
from acppo.coefficient import constraint_coefficient
from acppo.config import TASK_DEFAULTS, TUNED_FIELDS, PPOConfig
from acppo.networks import AdvantageNet, GaussianActor, ValueNet
from acppo.normalization import ValueNorm
from acppo.policy import (
    critic_loss,
    masked_log_prob_entropy,
    ppo_epochs,
    ratio_metrics,
    sample_gaussian,
)
from acppo.storage import Batch

__all__ = ["ACPPO", "PRESETS", "ACPPOConfig"]


@dataclass
class ACPPOConfig(PPOConfig):
    """An ACPPO run (ACPPO-PS, ACPPO-D or ACPPO-HA)."""

    algo: Literal["acppo-ps", "acppo-d", "acppo-ha"] = "acppo-ps"
    """acppo-ps (shared weights, soft threshold, eq. 20), acppo-d (shared weights, hard
    threshold, eq. 15) or acppo-ha (one network per agent, soft threshold)."""
    optimizer: Literal["rmsprop", "adam"] = "rmsprop"
    """RMSprop for ACPPO (paper §5), Adam otherwise."""
    ppo_epochs: int = 50
    """Policy epochs per iteration (paper Table 2: 50 for ACPPO)."""
    critic_epochs: int = 5
    """Epochs of the critic and of the advantage network per iteration."""
    value_loss: Literal["huber", "mse", "squared"] = "squared"
    """Critic loss: ``squared`` (``error^2``, eq. 22), Huber (MAPPO) or ``mse`` (HARL's
    ``0.5 * error^2``)."""
    value_clip: bool = False
    """Clip the new value predictions to ``old +- clip_eps`` (MAPPO's value clipping)."""
    alpha_eps: float = 0.2
    """Clip range of the soft coefficient, ``clip(exp(.), 1 - eps, 1 + eps)`` (eq. 20)."""
    advantage_source: Literal["gae", "network"] = "gae"
    """Which advantage enters eq. 21: the GAE estimate (default) or the advantage network."""

    def validate(self) -> ACPPOConfig:
        super().validate()
        if not 0.0 < self.alpha_eps < 1.0:
            raise ValueError(f"alpha_eps must be in (0, 1), got {self.alpha_eps!r}")
        return self

    @property
    def shared(self) -> bool:
        """Whether the agents share weights (ACPPO-PS and -D)."""
        return self.algo != "acppo-ha"

    @property
    def threshold(self) -> Literal["soft", "hard"]:
        """The coefficient rule: hard for ACPPO-D (eq. 15), soft otherwise (eq. 20)."""
        return "hard" if self.algo == "acppo-d" else "soft"


PRESETS: dict[str, ACPPOConfig] = {
    "paper": ACPPOConfig(),  # Tables 1-2 of the paper exactly
    "tuned": ACPPOConfig(**TUNED_FIELDS),  # the family's tuned values, with RMSprop
}


class ACPPO(Algorithm):
    """Actor, local critic and local advantage network of every agent, and their update.

    Args:
        cfg: The run's configuration (``algo`` selects sharing and threshold).
        spec: The env's padded sizes and action masks.
    """

    config_class = ACPPOConfig
    presets = PRESETS
    task_defaults = TASK_DEFAULTS

    def __init__(self, cfg: ACPPOConfig, spec: EnvSpec) -> None:
        super().__init__(cfg, spec)
        n_agents, obs_dim, act_dim = spec.n_agents, spec.obs_dim, spec.act_dim
        sharing = "shared" if cfg.shared else "heterogeneous"
        common = dict(
            n_agents=n_agents,
            sharing=sharing,
            hidden_sizes=cfg.hidden_sizes,
            activation=cfg.activation,
        )
        self.actor = GaussianActor(
            obs_dim, act_dim, std_x_coef=cfg.std_x_coef, std_y_coef=cfg.std_y_coef, **common
        )
        self.critic = ValueNet(obs_dim, **common)
        self.advantage = AdvantageNet(obs_dim, act_dim, **common)
        self.advantage_target = copy.deepcopy(self.advantage).requires_grad_(False)
        self.value_norm = ValueNorm((n_agents,)) if cfg.value_normalization else None
        self.actor_opt = make_optimizer(cfg.optimizer, self.actor.parameters(), cfg.actor_lr)
        self.critic_opt = make_optimizer(cfg.optimizer, self.critic.parameters(), cfg.critic_lr)
        self.advantage_opt = make_optimizer(
            cfg.optimizer, self.advantage.parameters(), cfg.critic_lr
        )

    # -- acting ---------------------------------------------------------------------------------

    def log_prob_entropy(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Masked log-probability and entropy, ``[B, A]`` each."""
        return masked_log_prob_entropy(self.actor.distribution(obs), actions, self.act_mask)

    @torch.no_grad()
    def act(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        deterministic: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Sample (or take the mean of) the policy: actions ``[N, A, act_dim]``, log-probs."""
        return sample_gaussian(self.actor, obs, self.act_mask, generator, deterministic)

    @torch.no_grad()
    def value(self, obs: torch.Tensor, state: torch.Tensor | None = None) -> torch.Tensor:
        """``V_i(o_i)`` in return units, ``[..., A]`` (local critics: the state is unused)."""
        v = self.critic(obs)
        return v if self.value_norm is None else self.value_norm.denormalize(v)

    # -- the update (Algorithm 1, lines 4-11) ---------------------------------------------------

    def update(self, batch: Batch, order: torch.Tensor, generator: torch.Generator) -> dict:
        """One iteration's update; returns scalar metrics for logging."""
        cfg = self.cfg
        metrics: dict[str, float] = {}

        # Line 4: target <- current advantage network.
        self.advantage_target.load_state_dict(self.advantage.state_dict())

        # Line 5: the advantage network regresses onto the estimate (eq. 18).
        for _ in range(cfg.critic_epochs):
            for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                pred = self.advantage(batch.obs[idx], batch.actions[idx])
                loss = (pred - batch.advantages[idx]).pow(2).mean()
                gradient_step(self.advantage_opt, self.advantage, loss, cfg.max_grad_norm)
        metrics["losses/advantage_loss"] = loss.item()

        # Lines 6-9: the change of each agent's advantage, and alpha over the policy subsets.
        with torch.no_grad():
            delta = self.advantage(batch.obs, batch.actions) - self.advantage_target(
                batch.obs, batch.actions
            )
            alpha = constraint_coefficient(
                delta, order, mode=cfg.threshold, eps=cfg.alpha_eps
            ).detach()
            if cfg.advantage_source == "network":
                adv = self.advantage(batch.obs, batch.actions)
            else:
                adv = batch.advantages
            if cfg.normalize_advantages:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            constrained = alpha * adv  # eq. 21's A-bar
        metrics["charts/alpha_mean"] = float(alpha.mean())
        metrics["charts/alpha_zero_fraction"] = float((alpha == 0).float().mean())

        # Line 10: the PPO clip loss on the constrained advantage (eq. 21).
        last = ppo_epochs(
            cfg,
            len(batch),
            generator,
            lambda idx: self.log_prob_entropy(batch.obs[idx], batch.actions[idx]),
            batch.log_probs,
            constrained,
            self.actor_opt,
            self.actor,
        )
        metrics.update(
            {
                "losses/policy_loss": last.policy_loss.item(),
                "losses/entropy": last.entropy.mean().item(),
                **ratio_metrics(last.ratio, cfg.clip_eps),
            }
        )

        # Line 11: the critic regresses onto the team return (eq. 22).
        targets, old = batch.returns, batch.values
        if self.value_norm is not None:
            self.value_norm.update(targets.reshape(-1, self.n_agents))
            targets, old = self.value_norm.normalize(targets), self.value_norm.normalize(old)
        for _ in range(cfg.critic_epochs):
            for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                loss = critic_loss(cfg, self.critic(batch.obs[idx]), old[idx], targets[idx])
                gradient_step(self.critic_opt, self.critic, loss, cfg.max_grad_norm)
        metrics["losses/value_loss"] = loss.item()
        metrics["charts/action_std"] = self.actor.std().mean().item()
        return metrics

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {
            "actor": self.actor_opt,
            "critic": self.critic_opt,
            "advantage": self.advantage_opt,
        }
