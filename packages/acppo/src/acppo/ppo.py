"""The PPO baselines' shared parts: their config, presets, actors, critics and the update (IPPO,
MAPPO, HAPPO, HATRPO build on it).

:class:`PPOAlgorithm` holds Gaussian actors and a critic and runs, per iteration,

1. the critic update (MAPPO's: value normalisation, Huber loss, value clipping), then
2. :meth:`PPOAlgorithm.policy_update`: here the clipped surrogate of every agent at once
   (IPPO/MAPPO); HAPPO and HATRPO override it with their sequential updates.

Actors are either one network for all agents (``shared``, with a one-hot agent id) or one network
per agent. PPO updates all agents' networks together, so the per-agent networks live stacked in
batched layers (one optimizer). HAPPO and HATRPO update one agent at a time, so they hold a list of
single-agent actors (:class:`acppo.networks.PerAgentActors`), each with its own optimizer where it has one: with
stacked weights, Adam's momentum would keep moving the agents that are not being updated.

The critic is local ``V_i(o_i)`` (IPPO) or centralised ``V(s)`` on the global state (MAPPO, HAPPO,
HATRPO); either way ``value()`` returns ``[N, A]`` (``V(s)`` repeated over agents), and all agents
share the team advantage.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import torch

from acppo.algorithm import Algorithm, EnvSpec, gradient_step, make_optimizer, minibatches
from acppo.config import TASK_DEFAULTS, TUNED_FIELDS, OnPolicyConfig, PPOConfig
from acppo.networks import GaussianActor, PerAgentActors, ValueNet
from acppo.normalization import ValueNorm
from acppo.overlap import side_by_side, use_side_by_side
from acppo.policy import (
    critic_loss,
    masked_log_prob_entropy,
    ppo_epochs,
    ratio_metrics,
    sample_gaussian,
)
from acppo.storage import Batch

__all__ = [
    "BaselineConfig",
    "PPOAlgorithm",
    "baseline_presets",
]


@dataclass
class BaselineConfig(PPOConfig):
    """The PPO baselines' fields on top of the on-policy family's."""

    shared: bool = True
    """Parameter sharing: one actor (and local critic) for all agents, with a one-hot agent id."""


def baseline_presets(config_class: type[OnPolicyConfig], **algo_fields) -> dict:
    """``paper``: Tables 1-2 (actor lr 5e-6, 5 epochs, Adam, the common values); ``tuned``: the
    family's :data:`acppo.config.TUNED_FIELDS` with Adam. Fields a config class does not have
    (HATRPO has no actor lr or epochs) are left out."""
    names = {f.name for f in dataclasses.fields(config_class)}

    def own(fields: dict) -> dict:
        return {k: v for k, v in fields.items() if k in names}

    paper = config_class(**own(dict(actor_lr=5e-6, ppo_epochs=5, optimizer="adam")), **algo_fields)
    return {"paper": paper, "tuned": dataclasses.replace(paper, **own(TUNED_FIELDS))}


class PPOAlgorithm(Algorithm):
    """Gaussian actors, a local or centralised critic, and the PPO update (see module docs).

    Subclasses set ``centralised_critic`` and ``per_agent_actors`` and may override
    :meth:`policy_update` and :meth:`actor_optimizers`.
    """

    task_defaults = TASK_DEFAULTS

    centralised_critic: ClassVar[bool] = True
    per_agent_actors: ClassVar[bool] = False

    def __init__(self, cfg: OnPolicyConfig, spec: EnvSpec) -> None:
        super().__init__(cfg, spec)
        a = spec.n_agents
        sharing = "shared" if getattr(cfg, "shared", False) else "heterogeneous"
        net = dict(hidden_sizes=cfg.hidden_sizes, activation=cfg.activation)
        if self.per_agent_actors:
            self.actor = PerAgentActors(
                spec.n_agents,
                spec.obs_dim,
                spec.act_dim,
                std_x_coef=cfg.std_x_coef,
                std_y_coef=cfg.std_y_coef,
                **net,
            )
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
        self.actor_opts = self.actor_optimizers()
        if self.centralised_critic:
            self.critic = ValueNet(spec.state_dim, None, **net)
            norm_shape: tuple[int, ...] = ()
        else:
            self.critic = ValueNet(spec.obs_dim, a, sharing, **net)
            norm_shape = (a,)
        self.value_norm = ValueNorm(norm_shape) if cfg.value_normalization else None
        self.critic_opt = make_optimizer(cfg.optimizer, self.critic.parameters(), cfg.critic_lr)

    def actor_optimizers(self) -> list[torch.optim.Optimizer]:
        """One optimizer per per-agent actor, or one for the multi-agent actor."""
        cfg = self.cfg
        actors = self.actor.actors if self.per_agent_actors else [self.actor]
        return [make_optimizer(cfg.optimizer, a.parameters(), cfg.actor_lr) for a in actors]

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
        return masked_log_prob_entropy(dist, actions[:, i], self.act_mask[i])

    def log_prob_entropy(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Every agent's masked log-probability and entropy, ``[B, A]`` each."""
        if self.per_agent_actors:
            pairs = [self.agent_log_prob_entropy(i, obs, actions) for i in range(self.n_agents)]
            return torch.stack([p[0] for p in pairs], -1), torch.stack([p[1] for p in pairs], -1)
        return masked_log_prob_entropy(self.actor.distribution(obs), actions, self.act_mask)

    # -- the update -----------------------------------------------------------------------------

    def advantages(self, batch: Batch) -> torch.Tensor:
        """The batch's GAE advantages ``[B, A]``, standardised if configured."""
        adv = batch.advantages
        if self.cfg.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        return adv

    def update(self, batch: Batch, order: torch.Tensor, generator: torch.Generator) -> dict:
        advantages = self.advantages(batch)
        if use_side_by_side(self.cfg):
            # The policy does not read the critic: it runs on a second thread meanwhile, with
            # the shuffles it would draw after the critic's.
            metrics, policy = side_by_side(
                generator,
                len(batch),
                self.cfg.critic_epochs,
                lambda g: self.critic_update(batch, g),
                lambda g: self.policy_update(batch, advantages, order, g),
            )
            metrics.update(policy)
        else:
            metrics = self.critic_update(batch, generator)
            metrics.update(self.policy_update(batch, advantages, order, generator))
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
                loss = critic_loss(cfg, pred, old[idx], targets[idx])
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
        last = ppo_epochs(
            self.cfg,
            len(batch),
            generator,
            lambda idx: self.log_prob_entropy(batch.obs[idx], batch.actions[idx]),
            batch.log_probs,
            advantages,
            self.actor_opts[0],
            self.actor,
        )
        return {
            "losses/policy_loss": last.policy_loss.item(),
            "losses/entropy": last.entropy.mean().item(),
            **ratio_metrics(last.ratio, self.cfg.clip_eps),
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        opts = {f"actor{i}": opt for i, opt in enumerate(self.actor_opts)}
        return {**opts, "critic": self.critic_opt}
