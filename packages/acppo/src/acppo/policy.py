"""The leaf layer every algorithm calls: the Gaussian policy's sampling and masked
log-probabilities, and the PPO losses.

Changing the PPO surrogate, its metrics or the critic loss means editing this module only. It
depends on torch and :mod:`acppo.networks` alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import torch
from torch import nn
from torch.distributions import Normal

from acppo.algorithm import gradient_step, minibatches
from acppo.networks import GaussianActor

__all__ = [
    "PPOStep",
    "clipped_surrogate",
    "critic_loss",
    "masked_log_prob",
    "masked_log_prob_entropy",
    "ppo_epochs",
    "ppo_loss",
    "ratio_metrics",
    "sample_gaussian",
    "value_loss",
]

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def sample_gaussian(
    actor: GaussianActor | nn.Module,
    obs: torch.Tensor,
    act_mask: torch.Tensor,
    generator: torch.Generator | None,
    deterministic: bool,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Actions ``mean + std * noise`` (the mean if deterministic) and their masked log-probs.

    ``actor`` has ``mean(obs)`` and ``std()``. The log-probability is computed from the noise,
    ``-noise^2 / 2 - log std - log sqrt(2 pi)``, which saves a second pass through the actor.
    """
    mean, std = actor.mean(obs), actor.std()
    if deterministic:
        noise = torch.zeros_like(mean)
    else:
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
    actions = mean + std * noise
    log_prob = (-0.5 * noise.square() - torch.log(std) - _LOG_SQRT_2PI) * act_mask
    return actions * act_mask, log_prob.sum(-1)


def masked_log_prob(dist: Normal, actions: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Log-probability of ``actions`` summed over the real action entries (``mask``): padded
    entries of smaller agents count for nothing."""
    return (dist.log_prob(actions) * mask).sum(-1)


def masked_log_prob_entropy(
    dist: Normal, actions: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`masked_log_prob` and the entropy summed over the same entries."""
    return masked_log_prob(dist, actions, mask), (dist.entropy() * mask).sum(-1)


def clipped_surrogate(
    ratio: torch.Tensor, advantages: torch.Tensor, clip_eps: float
) -> torch.Tensor:
    """PPO's ``min(r A, clip(r, 1 - eps, 1 + eps) A)``, elementwise."""
    clipped = torch.clamp(ratio, 1 - clip_eps, 1 + clip_eps)
    return torch.minimum(ratio * advantages, clipped * advantages)


def ppo_loss(
    log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor,
    entropy: torch.Tensor,
    clip_eps: float,
    entropy_coef: float,
    weights: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The clipped-surrogate loss with an entropy bonus: ``(loss, policy_loss, ratio)``.

    ``policy_loss = -mean(weights * clipped_surrogate)`` (``weights``: HAPPO's factor of the
    agents updated before, applied outside the clip; None for 1) and
    ``loss = policy_loss - entropy_coef * mean(entropy)``.
    """
    ratio = torch.exp(log_prob - old_log_prob)
    surrogate = clipped_surrogate(ratio, advantages, clip_eps)
    if weights is not None:
        surrogate = weights * surrogate
    policy_loss = -surrogate.mean()
    return policy_loss - entropy_coef * entropy.mean(), policy_loss, ratio


class PPOStep(NamedTuple):
    """The last mini-batch step of :func:`ppo_epochs`."""

    policy_loss: torch.Tensor
    entropy: torch.Tensor
    ratio: torch.Tensor


def ppo_epochs(
    cfg: Any,
    size: int,
    generator: torch.Generator,
    log_prob_entropy: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]],
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor | Callable[[int], torch.Tensor],
    optimizer: torch.optim.Optimizer,
    module: nn.Module,
    weights: torch.Tensor | None = None,
) -> PPOStep:
    """``cfg.ppo_epochs`` epochs of ``cfg.num_minibatches`` clipped-surrogate steps of
    ``module`` over a batch of ``size`` samples.

    ``log_prob_entropy(idx)`` gives the current policy's log-probabilities and entropies of the
    samples ``idx``; ``advantages`` is a tensor, or a function of the epoch returning one (an
    advantage recomputed every epoch); ``weights`` multiply the surrogate (:func:`ppo_loss`).
    """
    for epoch in range(cfg.ppo_epochs):
        adv = advantages(epoch) if callable(advantages) else advantages
        for idx in minibatches(size, cfg.num_minibatches, generator):
            log_prob, entropy = log_prob_entropy(idx)
            loss, policy_loss, ratio = ppo_loss(
                log_prob,
                old_log_prob[idx],
                adv[idx],
                entropy,
                cfg.clip_eps,
                cfg.entropy_coef,
                None if weights is None else weights[idx],
            )
            gradient_step(optimizer, module, loss, cfg.max_grad_norm)
    return PPOStep(policy_loss, entropy, ratio)


@torch.no_grad()
def ratio_metrics(ratio: torch.Tensor, clip_eps: float) -> dict[str, float]:
    """CleanRL's approximate KL ``E[(r - 1) - log r]`` and clip fraction."""
    return {
        "losses/approx_kl": float(((ratio - 1) - torch.log(ratio)).mean()),
        "losses/clipfrac": float(((ratio - 1).abs() > clip_eps).float().mean()),
    }


def value_loss(
    pred: torch.Tensor,
    old: torch.Tensor,
    target: torch.Tensor,
    kind: str,
    huber_delta: float,
    clip_eps: float | None,
) -> torch.Tensor:
    """A critic's loss: ``"huber"`` (MAPPO's, threshold ``huber_delta``), ``"mse"`` (HARL's
    ``0.5 * error^2``) or ``"squared"`` (``error^2``, eq. 22 as written); with ``clip_eps``
    (MAPPO's value clipping), the larger of the errors of the prediction and of the prediction
    clipped to ``old +- clip_eps``."""

    def error(x: torch.Tensor) -> torch.Tensor:
        if kind == "huber":
            return nn.functional.huber_loss(x, target, reduction="none", delta=huber_delta)
        if kind == "mse":
            return 0.5 * (target - x).square()
        return (x - target).pow(2)

    loss = error(pred)
    if clip_eps is not None:
        clipped = old + torch.clamp(pred - old, -clip_eps, clip_eps)
        loss = torch.maximum(loss, error(clipped))
    return loss.mean()


def critic_loss(cfg, pred: torch.Tensor, old: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """:func:`value_loss` as ``cfg`` configures it (``value_loss``, ``huber_delta``,
    ``value_clip`` with range ``clip_eps``)."""
    clip = cfg.clip_eps if cfg.value_clip else None
    return value_loss(pred, old, target, cfg.value_loss, cfg.huber_delta, clip)
