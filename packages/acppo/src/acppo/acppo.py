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

import torch
from torch import nn

from acppo.coefficient import constraint_coefficient
from acppo.config import ACPPOConfig
from acppo.networks import AdvantageNet, GaussianActor, ValueNet
from acppo.normalization import ValueNorm


@dataclass
class Batch:
    """One iteration's samples, flattened over time and envs: ``B = T * N``."""

    obs: torch.Tensor  # [B, A, obs_dim]
    actions: torch.Tensor  # [B, A, act_dim] (as sampled, before clipping to the action box)
    log_probs: torch.Tensor  # [B, A]
    advantages: torch.Tensor  # [B, A] (GAE)
    returns: torch.Tensor  # [B, A]


def _optimizer(kind: str, params, lr: float) -> torch.optim.Optimizer:
    if kind == "rmsprop":
        return torch.optim.RMSprop(params, lr=lr)
    return torch.optim.Adam(params, lr=lr)


class ACPPO(nn.Module):
    """Actor, local critic and local advantage network of every agent, and their update.

    Args:
        cfg: The run's configuration (``algo`` selects sharing and threshold).
        n_agents: Number of agents.
        obs_dim, act_dim: Padded per-agent sizes.
        act_mask: ``[A, act_dim]`` bools, the real action entries.
    """

    def __init__(
        self, cfg: ACPPOConfig, n_agents: int, obs_dim: int, act_dim: int, act_mask: torch.Tensor
    ) -> None:
        super().__init__()
        self.cfg = cfg
        self.n_agents = n_agents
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
        self.register_buffer("act_mask", act_mask.to(torch.float32))
        self.actor_opt = _optimizer(cfg.optimizer, self.actor.parameters(), cfg.actor_lr)
        self.critic_opt = _optimizer(cfg.optimizer, self.critic.parameters(), cfg.critic_lr)
        self.advantage_opt = _optimizer(cfg.optimizer, self.advantage.parameters(), cfg.critic_lr)

    # -- acting ---------------------------------------------------------------------------------

    def log_prob_entropy(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Masked log-probability and entropy, ``[B, A]`` each."""
        dist = self.actor.distribution(obs)
        mask = self.act_mask
        return (dist.log_prob(actions) * mask).sum(-1), (dist.entropy() * mask).sum(-1)

    @torch.no_grad()
    def act(
        self, obs: torch.Tensor, generator: torch.Generator | None = None, deterministic=False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Sample (or take the mean of) the policy: actions ``[N, A, act_dim]``, log-probs."""
        mean, std = self.actor.mean(obs), self.actor.std()
        if deterministic:
            actions = mean
        else:
            noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
            actions = mean + std * noise
        log_prob, _ = self.log_prob_entropy(obs, actions)
        return actions * self.act_mask, log_prob

    @torch.no_grad()
    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """``V_i(o_i)`` in return units, ``[..., A]``."""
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
            for idx in self._minibatches(len(batch.obs), generator):
                pred = self.advantage(batch.obs[idx], batch.actions[idx])
                loss = (pred - batch.advantages[idx]).pow(2).mean()
                self._step(self.advantage_opt, self.advantage, loss)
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
        for _ in range(cfg.ppo_epochs):
            for idx in self._minibatches(len(batch.obs), generator):
                log_prob, entropy = self.log_prob_entropy(batch.obs[idx], batch.actions[idx])
                ratio = torch.exp(log_prob - batch.log_probs[idx])
                a = constrained[idx]
                surrogate = torch.minimum(
                    ratio * a, torch.clamp(ratio, 1 - cfg.clip_eps, 1 + cfg.clip_eps) * a
                )
                policy_loss = -surrogate.mean()
                entropy_loss = -entropy.mean()
                loss = policy_loss + cfg.entropy_coef * entropy_loss
                self._step(self.actor_opt, self.actor, loss)
        with torch.no_grad():
            approx_kl = ((ratio - 1) - torch.log(ratio)).mean()
            clipfrac = ((ratio - 1).abs() > cfg.clip_eps).float().mean()
        metrics.update(
            {
                "losses/policy_loss": policy_loss.item(),
                "losses/entropy": -entropy_loss.item(),
                "losses/approx_kl": float(approx_kl),
                "losses/clipfrac": float(clipfrac),
            }
        )

        # Line 11: the critic regresses onto the team return (eq. 22).
        targets = batch.returns
        if self.value_norm is not None:
            self.value_norm.update(targets.reshape(-1, self.n_agents))
            targets = self.value_norm.normalize(targets)
        for _ in range(cfg.critic_epochs):
            for idx in self._minibatches(len(batch.obs), generator):
                loss = (self.critic(batch.obs[idx]) - targets[idx]).pow(2).mean()
                self._step(self.critic_opt, self.critic, loss)
        metrics["losses/value_loss"] = loss.item()
        metrics["charts/action_std"] = self.actor.std().mean().item()
        return metrics

    def _minibatches(self, size: int, generator: torch.Generator):
        perm = torch.randperm(size, generator=generator)
        return torch.tensor_split(perm, self.cfg.num_minibatches)

    def _step(self, optimizer: torch.optim.Optimizer, module: nn.Module, loss: torch.Tensor):
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite loss {float(loss)}")
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(module.parameters(), self.cfg.max_grad_norm)
        optimizer.step()

    def optimizer_state(self) -> dict:
        return {
            "actor": self.actor_opt.state_dict(),
            "critic": self.critic_opt.state_dict(),
            "advantage": self.advantage_opt.state_dict(),
        }

    def load_optimizer_state(self, state: dict) -> None:
        self.actor_opt.load_state_dict(state["actor"])
        self.critic_opt.load_state_dict(state["critic"])
        self.advantage_opt.load_state_dict(state["advantage"])
