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
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch

from acppo.algorithm import Algorithm, EnvSpec, gradient_step, make_optimizer, minibatches
from acppo.coefficient import constraint_coefficient
from acppo.config import TASK_DEFAULTS, TUNED_FIELDS, PPOConfig
from acppo.networks import (
    AdvantageNet,
    GaussianActor,
    PerAgentActors,
    ValueNet,
    without_grad,
)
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

__all__ = ["ACPPO", "LEGACY_FIELDS", "PRESETS", "ACPPOConfig", "coefficient_diagnostics"]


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
    critic_input: Literal["state", "obs"] = "state"
    """What the critic and the advantage network see: the state, ``V_i(s)`` and
    ``A_i(s, a_i)`` as the paper writes them (eq. 18, 22; with a one-hot agent id where weights
    are shared), or each agent's observation, ``V_i(o_i)`` and ``A_i(o_i, a_i)`` (the reading
    of earlier versions, kept so that their results reproduce). The actors always see ``o_i``."""
    alpha_eps: float = 0.2
    """Clip range of the soft coefficient, ``clip(exp(.), 1 - eps, 1 + eps)`` (eq. 20)."""
    advantage_source: Literal["gae", "network"] = "gae"
    """Which advantage enters eq. 21: the GAE estimate (default) or the advantage network."""
    delta_centering: bool | Literal["agents"] = False
    """Centre ``delta`` before the ratio of eq. 14. ``True``: each agent's over the batch (removes
    a shift of the shared network's output common to all samples); ``"agents"``: each sample's
    over its agents (removes the shift common to the agents of one state, which makes the
    deltas share a sign almost everywhere; soft threshold only, as the last agent's subset
    change is then zero by construction)."""
    coefficient_every: Literal["iteration", "epoch"] = "iteration"
    """Compute alpha once per iteration (after the advantage network's ``critic_epochs``), or
    before every policy epoch: the target is refreshed and the advantage network takes one
    regression epoch, so ``delta`` is the change of that epoch (section 3.2: "at each epoch,
    the target network provides the previous local advantage"; the advantage network then
    takes ``ppo_epochs`` regression epochs per iteration)."""
    coefficient: Literal["computed", "one"] = "computed"
    """``one`` fixes alpha at 1 (the mechanism switched off, the control of the ablation)."""
    update_scheme: Literal["simultaneous", "sequential"] = "simultaneous"
    """ACPPO-HA only: update all agents at once, or one after another in the iteration's order,
    each weighted by the product of the ratios of the agents updated before it (section 5.2's
    "heterogeneous agent structure with a sequential scheme")."""

    def validate(self) -> ACPPOConfig:
        super().validate()
        if not 0.0 < self.alpha_eps < 1.0:
            raise ValueError(f"alpha_eps must be in (0, 1), got {self.alpha_eps!r}")
        if self.update_scheme == "sequential" and self.shared:
            raise ValueError(
                f"update_scheme='sequential' needs one network per agent (acppo-ha), not "
                f"{self.algo!r}"
            )
        if self.delta_centering == "agents" and self.threshold == "hard":
            raise ValueError(
                "delta_centering='agents' zeroes the last agent's subset change by construction, "
                "so the hard threshold (acppo-d) would read the sign of rounding noise there: use "
                "it with acppo-ps or acppo-ha, or delta_centering=True"
            )
        if self.update_scheme == "sequential" and self.coefficient_every == "epoch":
            raise ValueError(
                "update_scheme='sequential' computes alpha once per iteration: use "
                "coefficient_every='iteration'"
            )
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
    "paper": ACPPOConfig(),  # Tables 1-2 of the paper exactly (eq. 22's squared error)
    # The family's tuned values and the baselines' critic loss (Huber, value clipping), so a
    # comparison differs in the algorithm; RMSprop stays, as the paper prescribes it.
    "tuned": ACPPOConfig(**TUNED_FIELDS, value_loss="huber", value_clip=True),
}
LEGACY_FIELDS: dict[str, object] = dict(critic_input="obs", value_loss="squared", value_clip=False)
"""The fields that give back the ``tuned`` ACPPO runs of earlier versions (docs/results.md)."""


@torch.no_grad()
def coefficient_diagnostics(
    alpha: torch.Tensor, delta: torch.Tensor, cfg: ACPPOConfig
) -> dict[str, float]:
    """How informative alpha is: the fractions of coefficients at the lower bound (soft:
    ``1 - eps``; hard: 0), at the upper one (``1 + eps``; hard: 1) and in between, and the
    fraction of samples in which every agent's ``delta`` has the same sign."""
    if cfg.threshold == "hard":
        low, high = alpha == 0, alpha == 1
    else:
        low = alpha <= (1 - cfg.alpha_eps) * (1 + 1e-6)
        high = alpha >= (1 + cfg.alpha_eps) * (1 - 1e-6)
    same_sign = (delta > 0).all(-1) | (delta < 0).all(-1)
    return {
        "charts/alpha_mean": float(alpha.mean()),
        "charts/alpha_zero_fraction": float((alpha == 0).float().mean()),
        "charts/alpha_low_fraction": float(low.float().mean()),
        "charts/alpha_high_fraction": float(high.float().mean()),
        "charts/alpha_interior_fraction": float((~low & ~high).float().mean()),
        "charts/delta_same_sign_fraction": float(same_sign.float().mean()),
    }


def explained_variance(pred: torch.Tensor, target: torch.Tensor) -> float:
    """``1 - Var(target - pred) / Var(target)`` (NaN for a constant target)."""
    var = target.var()
    return float(1 - (target - pred).var() / var) if var > 0 else math.nan


class ACPPO(Algorithm):
    """Actor, critic and advantage network of every agent, and their update.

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
        net = dict(hidden_sizes=cfg.hidden_sizes, activation=cfg.activation)
        common = dict(n_agents=n_agents, sharing=sharing, **net)
        std = dict(std_x_coef=cfg.std_x_coef, std_y_coef=cfg.std_y_coef)
        self.sequential = cfg.update_scheme == "sequential"
        if self.sequential:  # one module and optimizer per agent
            self.actor = PerAgentActors(n_agents, obs_dim, act_dim, **std, **net)
        else:
            self.actor = GaussianActor(obs_dim, act_dim, **std, **common)
        critic_dim = spec.state_dim if cfg.critic_input == "state" else obs_dim
        self.critic = ValueNet(critic_dim, **common)
        self.advantage = AdvantageNet(critic_dim, act_dim, **common)
        self.advantage_target = copy.deepcopy(self.advantage).requires_grad_(False)
        self.value_norm = ValueNorm((n_agents,)) if cfg.value_normalization else None
        actors = self.actor.actors if self.sequential else [self.actor]
        self.actor_opts = [
            make_optimizer(cfg.optimizer, a.parameters(), cfg.actor_lr) for a in actors
        ]
        self.critic_opt = make_optimizer(cfg.optimizer, self.critic.parameters(), cfg.critic_lr)
        self.advantage_opt = make_optimizer(
            cfg.optimizer, self.advantage.parameters(), cfg.critic_lr
        )

    def critic_in(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The critics' per-agent input ``[..., A, features]``: the state repeated for every
        agent, or the observations."""
        if self.cfg.critic_input == "obs":
            return obs
        return state.unsqueeze(-2).expand(*state.shape[:-1], self.n_agents, state.shape[-1])

    # -- acting ---------------------------------------------------------------------------------

    def log_prob_entropy(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Masked log-probability and entropy, ``[B, A]`` each."""
        if self.sequential:
            pairs = [self.agent_log_prob_entropy(i, obs, actions) for i in range(self.n_agents)]
            return torch.stack([p[0] for p in pairs], -1), torch.stack([p[1] for p in pairs], -1)
        return masked_log_prob_entropy(self.actor.distribution(obs), actions, self.act_mask)

    def agent_log_prob_entropy(
        self, i: int, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Agent ``i``'s (sequential scheme: its own module's), ``[B]`` each."""
        dist = self.actor[i].distribution(obs[:, i])
        return masked_log_prob_entropy(dist, actions[:, i], self.act_mask[i])

    @without_grad
    def act(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        deterministic: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Sample (or take the mean of) the policy: actions ``[N, A, act_dim]``, log-probs."""
        return sample_gaussian(self.actor, obs, self.act_mask, generator, deterministic)

    @without_grad
    def value(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """``V_i(s)`` (or ``V_i(o_i)``) in return units, ``[..., A]``."""
        v = self.critic(self.critic_in(obs, state))
        return v if self.value_norm is None else self.value_norm.denormalize(v)

    # -- the update (Algorithm 1, lines 4-11) ---------------------------------------------------

    def update(self, batch: Batch, order: torch.Tensor, generator: torch.Generator) -> dict:
        """One iteration's update; returns scalar metrics for logging."""
        x = self.critic_in(batch.obs, batch.states)
        if use_side_by_side(self.cfg):
            # The critic (line 11) depends on nothing lines 4-10 change: it runs on a second
            # thread meanwhile, with the shuffles it would draw after theirs.
            metrics, value_loss = side_by_side(
                generator,
                len(batch),
                self.policy_draws(),
                lambda g: self.policy_side(x, batch, order, g),
                lambda g: self.critic_update(x, batch, g),
            )
        else:
            metrics = self.policy_side(x, batch, order, generator)
            value_loss = self.critic_update(x, batch, generator)
        metrics["losses/value_loss"] = value_loss
        metrics["charts/action_std"] = self.actor.std().mean().item()
        return metrics

    def policy_draws(self) -> int:
        """The mini-batch shuffles :meth:`policy_side` draws."""
        cfg = self.cfg
        policy = cfg.ppo_epochs * (self.n_agents if self.sequential else 1)
        if cfg.coefficient_every == "iteration":
            return cfg.critic_epochs + policy
        return cfg.ppo_epochs + policy  # one advantage epoch before each policy epoch

    def policy_side(
        self, x: torch.Tensor, batch: Batch, order: torch.Tensor, generator: torch.Generator
    ) -> dict[str, float]:
        """Algorithm 1, lines 4-10: the advantage network, the coefficient and the policy."""
        cfg = self.cfg
        metrics: dict[str, float] = {}
        if cfg.coefficient_every == "iteration":
            # Lines 4-5: target <- current, then the regression onto the estimate (eq. 18).
            self.advantage_target.load_state_dict(self.advantage.state_dict())
            self.advantage_epochs(x, batch, cfg.critic_epochs, generator, metrics)
            constrained = self.constrained_advantage(x, batch, order, metrics)
        else:

            def constrained(epoch: int) -> torch.Tensor:  # lines 4-9 before every epoch
                del epoch
                self.advantage_target.load_state_dict(self.advantage.state_dict())
                self.advantage_epochs(x, batch, 1, generator, metrics)
                return self.constrained_advantage(x, batch, order, metrics)

        # Line 10: the PPO clip loss on the constrained advantage (eq. 21).
        metrics.update(self.policy_update(batch, constrained, order, generator))
        return metrics

    def critic_update(self, x: torch.Tensor, batch: Batch, generator: torch.Generator) -> float:
        """Line 11: the critic regresses onto the team return (eq. 22); the last loss."""
        cfg = self.cfg
        targets, old = batch.returns, batch.values
        if self.value_norm is not None:
            self.value_norm.update(targets.reshape(-1, self.n_agents))
            targets, old = self.value_norm.normalize(targets), self.value_norm.normalize(old)
        for _ in range(cfg.critic_epochs):
            for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                loss = critic_loss(cfg, self.critic(x[idx]), old[idx], targets[idx])
                gradient_step(self.critic_opt, self.critic, loss, cfg.max_grad_norm)
        return loss.item()

    def advantage_epochs(
        self,
        x: torch.Tensor,
        batch: Batch,
        epochs: int,
        generator: torch.Generator,
        metrics: dict[str, float],
    ) -> None:
        """``epochs`` epochs of the advantage network's regression onto the estimate (eq. 18)."""
        cfg = self.cfg
        for _ in range(epochs):
            for idx in minibatches(len(batch), cfg.num_minibatches, generator):
                pred = self.advantage(x[idx], batch.actions[idx])
                loss = (pred - batch.advantages[idx]).pow(2).mean()
                gradient_step(self.advantage_opt, self.advantage, loss, cfg.max_grad_norm)
        metrics["losses/advantage_loss"] = loss.item()

    @torch.no_grad()
    def constrained_advantage(
        self, x: torch.Tensor, batch: Batch, order: torch.Tensor, metrics: dict[str, float]
    ) -> torch.Tensor:
        """Lines 6-9 and eq. 21's ``A-bar = alpha * A`` (standardised if configured), with the
        coefficient's diagnostics in ``metrics``."""
        cfg = self.cfg
        current = self.advantage(x, batch.actions)
        delta = current - self.advantage_target(x, batch.actions)
        if cfg.delta_centering == "agents":
            delta = delta - delta.mean(1, keepdim=True)
        elif cfg.delta_centering:
            delta = delta - delta.mean(0)
        if cfg.coefficient == "one":
            alpha = torch.ones_like(delta)
        else:
            alpha = constraint_coefficient(delta, order, mode=cfg.threshold, eps=cfg.alpha_eps)
        adv = current if cfg.advantage_source == "network" else batch.advantages
        if cfg.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        metrics.update(coefficient_diagnostics(alpha, delta, cfg))
        metrics["charts/advantage_explained_variance"] = explained_variance(
            current, batch.advantages
        )
        return alpha * adv

    def policy_update(
        self,
        batch: Batch,
        constrained: torch.Tensor | Callable[[int], torch.Tensor],
        order: torch.Tensor,
        generator: torch.Generator,
    ) -> dict[str, float]:
        """PPO on the constrained advantage: all agents at once, or (sequential scheme) one
        after another in ``order``, each weighted by the earlier agents' ratios."""
        cfg = self.cfg
        if not self.sequential:
            last = ppo_epochs(
                cfg,
                len(batch),
                generator,
                lambda idx: self.log_prob_entropy(batch.obs[idx], batch.actions[idx]),
                batch.log_probs,
                constrained,
                self.actor_opts[0],
                self.actor,
            )
            ratio = last.ratio
        else:
            factor, ratios = torch.ones(len(batch)), []
            for i in order.tolist():
                last = ppo_epochs(
                    cfg,
                    len(batch),
                    generator,
                    lambda idx, i=i: self.agent_log_prob_entropy(
                        i, batch.obs[idx], batch.actions[idx]
                    ),
                    batch.log_probs[:, i],
                    constrained[:, i],
                    self.actor_opts[i],
                    self.actor[i],
                    weights=factor,
                )
                with torch.no_grad():
                    new, _ = self.agent_log_prob_entropy(i, batch.obs, batch.actions)
                ratios.append(torch.exp(new - batch.log_probs[:, i]))
                factor = factor * ratios[-1]
            ratio = torch.stack(ratios, -1)
        return {
            "losses/policy_loss": last.policy_loss.item(),
            "losses/entropy": last.entropy.mean().item(),
            **ratio_metrics(ratio, cfg.clip_eps),
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        actors = (
            {"actor": self.actor_opts[0]}
            if not self.sequential
            else {f"actor{i}": opt for i, opt in enumerate(self.actor_opts)}
        )
        return {**actors, "critic": self.critic_opt, "advantage": self.advantage_opt}
