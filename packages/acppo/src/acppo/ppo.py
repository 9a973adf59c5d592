"""The PPO family's shared parts: config, actors, critics and the clipped update (IPPO, MAPPO,
HAPPO, HATRPO build on it).

:class:`PPOAlgorithm` holds Gaussian actors and a critic and runs, per iteration,

1. the critic update (MAPPO's: value normalisation, Huber loss, value clipping), then
2. :meth:`PPOAlgorithm.policy_update`: here the clipped surrogate of every agent at once
   (IPPO/MAPPO); HAPPO and HATRPO override it with their sequential updates.

Actors are either one network for all agents (``shared``, with a one-hot agent id) or one network
per agent. PPO updates all agents' networks together, so the per-agent networks live stacked in
batched layers (one optimizer). HAPPO and HATRPO update one agent at a time, so they hold a list of
single-agent actors with an optimizer each (:class:`PerAgentActors`): with stacked weights, Adam's
momentum would keep moving the agents that are not being updated.

The critic is local ``V_i(o_i)`` (IPPO) or centralised ``V(s)`` on the global state (MAPPO, HAPPO,
HATRPO); either way ``value()`` returns ``[N, A]`` (``V(s)`` repeated over agents), and all agents
share the team advantage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import torch
from torch import nn

from acppo.acppo import sample_gaussian
from acppo.algorithm import Algorithm, EnvSpec, gradient_step, make_optimizer, minibatches
from acppo.config import PPOConfig, check_positive_floats
from acppo.networks import GaussianActor, ValueNet
from acppo.normalization import ValueNorm
from acppo.storage import Batch

__all__ = [
    "BaselineConfig",
    "PPOAlgorithm",
    "PerAgentActors",
    "clipped_surrogate",
    "value_loss",
]


@dataclass
class BaselineConfig(PPOConfig):
    """The PPO baselines' fields on top of the on-policy family's."""

    shared: bool = True
    """Parameter sharing: one actor (and local critic) for all agents, with a one-hot agent id."""
    value_loss: Literal["huber", "mse"] = "huber"
    """Critic loss (MAPPO: Huber)."""
    huber_delta: float = 10.0
    """Huber loss threshold (MAPPO: 10)."""
    value_clip: bool = True
    """Clip the new value predictions to ``old +- clip_eps`` (MAPPO's value clipping)."""

    def validate(self) -> BaselineConfig:
        super().validate()
        check_positive_floats(self, ("huber_delta",))
        return self


def clipped_surrogate(
    ratio: torch.Tensor, advantages: torch.Tensor, clip_eps: float
) -> torch.Tensor:
    """PPO's ``min(r A, clip(r, 1 - eps, 1 + eps) A)``, elementwise."""
    clipped = torch.clamp(ratio, 1 - clip_eps, 1 + clip_eps)
    return torch.minimum(ratio * advantages, clipped * advantages)


def value_loss(
    pred: torch.Tensor,
    old: torch.Tensor,
    target: torch.Tensor,
    cfg: BaselineConfig,
) -> torch.Tensor:
    """MAPPO's critic loss: Huber (or squared) error, with value clipping the larger of the
    clipped and unclipped errors."""

    def error(x: torch.Tensor) -> torch.Tensor:
        diff = target - x
        if cfg.value_loss == "huber":
            return nn.functional.huber_loss(x, target, reduction="none", delta=cfg.huber_delta)
        return 0.5 * diff.square()

    loss = error(pred)
    if cfg.value_clip:
        clipped = old + torch.clamp(pred - old, -cfg.clip_eps, cfg.clip_eps)
        loss = torch.maximum(loss, error(clipped))
    return loss.mean()


class PerAgentActors(nn.Module):
    """One single-agent Gaussian actor per agent, each with its own optimizer (sequential
    updates); ``mean``/``std`` give the ``[..., A, act_dim]`` stacks like a multi-agent actor."""

    def __init__(self, cfg: PPOConfig, spec: EnvSpec) -> None:
        super().__init__()
        self.actors = nn.ModuleList(
            GaussianActor(
                spec.obs_dim,
                spec.act_dim,
                None,
                hidden_sizes=cfg.hidden_sizes,
                activation=cfg.activation,
                std_x_coef=cfg.std_x_coef,
                std_y_coef=cfg.std_y_coef,
            )
            for _ in range(spec.n_agents)
        )

    def __len__(self) -> int:
        return len(self.actors)

    def __getitem__(self, i: int) -> GaussianActor:
        return self.actors[i]

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.stack([a.mean(obs[..., i, :]) for i, a in enumerate(self.actors)], dim=-2)

    def std(self) -> torch.Tensor:
        return torch.stack([a.std() for a in self.actors])


class PPOAlgorithm(Algorithm):
    """Gaussian actors, a local or centralised critic, and the PPO update (see module docs).

    Subclasses set ``centralised_critic`` and ``per_agent_actors`` and may override
    :meth:`policy_update`.
    """

    centralised_critic: ClassVar[bool] = True
    per_agent_actors: ClassVar[bool] = False

    def __init__(self, cfg: BaselineConfig, spec: EnvSpec) -> None:
        super().__init__(cfg, spec)
        a = spec.n_agents
        sharing = "shared" if cfg.shared else "heterogeneous"
        net = dict(hidden_sizes=cfg.hidden_sizes, activation=cfg.activation)
        if self.per_agent_actors:
            self.actor = PerAgentActors(cfg, spec)
            self.actor_opts = [
                make_optimizer(cfg.optimizer, actor.parameters(), cfg.actor_lr)
                for actor in self.actor.actors
            ]
        else:
            self.actor = GaussianActor(
                spec.obs_dim,
                spec.act_dim,
                a,
                sharing,
                std_x_coef=cfg.std_x_coef,
                std_y_coef=cfg.std_y_coef,
                **net,
            )
            self.actor_opts = [make_optimizer(cfg.optimizer, self.actor.parameters(), cfg.actor_lr)]
        if self.centralised_critic:
            self.critic = ValueNet(spec.state_dim, None, **net)
            norm_shape: tuple[int, ...] = ()
        else:
            self.critic = ValueNet(spec.obs_dim, a, sharing, **net)
            norm_shape = (a,)
        self.value_norm = ValueNorm(norm_shape) if cfg.value_normalization else None
        self.critic_opt = make_optimizer(cfg.optimizer, self.critic.parameters(), cfg.critic_lr)

    # -- acting ---------------------------------------------------------------------------------

    @torch.no_grad()
    def act(self, obs, state=None, generator=None, deterministic=False):
        return sample_gaussian(self.actor, obs, self.act_mask, generator, deterministic)

    def _critic_out(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Normalised critic output: ``[B]`` (centralised) or ``[B, A]`` (local)."""
        return self.critic(state) if self.centralised_critic else self.critic(obs)

    @torch.no_grad()
    def value(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        v = self._critic_out(obs, state)
        if self.value_norm is not None:
            v = self.value_norm.denormalize(v)
        return v.unsqueeze(-1).expand(*v.shape, self.n_agents) if self.centralised_critic else v

    # -- log-probabilities ----------------------------------------------------------------------

    def agent_log_prob_entropy(
        self, i: int, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Agent ``i``'s masked log-probability and entropy, ``[B]`` each (per-agent actors)."""
        dist = self.actor[i].distribution(obs[:, i])
        mask = self.act_mask[i]
        return (dist.log_prob(actions[:, i]) * mask).sum(-1), (dist.entropy() * mask).sum(-1)

    def log_prob_entropy(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Every agent's masked log-probability and entropy, ``[B, A]`` each."""
        if self.per_agent_actors:
            pairs = [self.agent_log_prob_entropy(i, obs, actions) for i in range(self.n_agents)]
            return torch.stack([p[0] for p in pairs], -1), torch.stack([p[1] for p in pairs], -1)
        dist = self.actor.distribution(obs)
        mask = self.act_mask
        return (dist.log_prob(actions) * mask).sum(-1), (dist.entropy() * mask).sum(-1)

    # -- the update -----------------------------------------------------------------------------

    def advantages(self, batch: Batch) -> torch.Tensor:
        """The batch's GAE advantages ``[B, A]``, standardised if configured."""
        adv = batch.advantages
        if self.cfg.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        return adv

    def update(self, batch: Batch, order: torch.Tensor, generator: torch.Generator) -> dict:
        metrics = self.critic_update(batch, generator)
        metrics.update(self.policy_update(batch, self.advantages(batch), order, generator))
        metrics["charts/action_std"] = self.actor.std().mean().item()
        return metrics

    def critic_update(self, batch: Batch, generator: torch.Generator) -> dict:
        """MAPPO's critic update on the (normalised) returns."""
        cfg = self.cfg
        targets = batch.returns[:, 0] if self.centralised_critic else batch.returns
        old = batch.values[:, 0] if self.centralised_critic else batch.values
        if self.value_norm is not None:
            self.value_norm.update(targets.reshape(-1, *self.value_norm.shape))
            targets, old = self.value_norm.normalize(targets), self.value_norm.normalize(old)
        for _ in range(cfg.critic_epochs):
            for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                pred = self._critic_out(batch.obs[idx], batch.states[idx])
                loss = value_loss(pred, old[idx], targets[idx], cfg)
                gradient_step(self.critic_opt, self.critic, loss, cfg.max_grad_norm)
        return {"losses/value_loss": loss.item()}

    def policy_update(
        self,
        batch: Batch,
        advantages: torch.Tensor,
        order: torch.Tensor,
        generator: torch.Generator,
    ) -> dict:
        """IPPO/MAPPO: every agent's clipped surrogate at once (the order is unused)."""
        cfg = self.cfg
        for _ in range(cfg.ppo_epochs):
            for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                log_prob, entropy = self.log_prob_entropy(batch.obs[idx], batch.actions[idx])
                ratio = torch.exp(log_prob - batch.log_probs[idx])
                policy_loss = -clipped_surrogate(ratio, advantages[idx], cfg.clip_eps).mean()
                loss = policy_loss - cfg.entropy_coef * entropy.mean()
                gradient_step(self.actor_opts[0], self.actor, loss, cfg.max_grad_norm)
        return {
            "losses/policy_loss": policy_loss.item(),
            "losses/entropy": entropy.mean().item(),
            **ratio_metrics(ratio, cfg.clip_eps),
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        opts = {f"actor{i}": opt for i, opt in enumerate(self.actor_opts)}
        return {**opts, "critic": self.critic_opt}


@torch.no_grad()
def ratio_metrics(ratio: torch.Tensor, clip_eps: float) -> dict[str, float]:
    """CleanRL's approximate KL ``E[(r - 1) - log r]`` and clip fraction."""
    return {
        "losses/approx_kl": float(((ratio - 1) - torch.log(ratio)).mean()),
        "losses/clipfrac": float(((ratio - 1).abs() > clip_eps).float().mean()),
    }
