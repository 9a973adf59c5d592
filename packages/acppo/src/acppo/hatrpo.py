"""HATRPO (Kuba et al., 2022): HAPPO's sequential scheme with a trust-region step per agent.

Same agent order, centralised critic and factor ``M = (prod_{k < m} r_{i_k}) * A`` as
:mod:`acppo.happo`. Agent ``i_m``'s step maximises the surrogate ``L(theta) = E[r_m M]`` subject to
``E[KL(pi_old || pi_theta)] <= delta`` (the KL threshold, paper Table 2: 5e-3):

1. ``g = grad L``; ``x = H^-1 g`` by conjugate gradient (10 iterations) on the Fisher-vector
   product ``H v = grad((grad KL) . v) + damping v`` (damping 0.1);
2. the full step ``s = sqrt(2 delta / (x . H x)) x``, expected improvement ``g . s``;
3. backtracking line search over ``theta_old + 0.8^k s``, ``k = 0..9``: the first candidate with
   ``KL <= delta``, an improvement ``L_new - L_old > 0`` and an improvement ratio (actual over
   expected, the expectation shrunk with the step) ``>= accept_ratio`` (0.5) is taken; if none is,
   the parameters are restored. A rejected step is logged (``charts/linesearch_rejected``, the
   count in the iteration, and a ``logging`` message), never an error.

The KL is analytic between diagonal Gaussians, summed over the agent's real action entries.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch
from torch.nn.utils import parameters_to_vector

from acppo.config import OnPolicyConfig, check_positive_floats, check_positive_ints
from acppo.happo import HAPPO, check_heterogeneous
from acppo.networks import GaussianActor
from acppo.policy import masked_log_prob
from acppo.ppo import baseline_presets
from acppo.storage import Batch

__all__ = [
    "HATRPO",
    "PRESETS",
    "HATRPOConfig",
    "conjugate_gradient",
    "gaussian_kl",
    "trust_region_step",
]

log = logging.getLogger(__name__)


@dataclass
class HATRPOConfig(OnPolicyConfig):
    """A HATRPO run: one actor per agent, each moved by a trust-region step (so no actor
    learning rate, policy epochs or entropy bonus; ``clip_eps`` is the critic's value
    clipping range)."""

    algo: Literal["hatrpo"] = "hatrpo"
    """hatrpo."""
    kl_threshold: float = 5e-3
    """Trust-region radius delta on the mean KL (paper Table 2: 5e-3)."""
    accept_ratio: float = 0.5
    """Minimum actual / expected improvement to accept a line-search step (paper: 0.5)."""
    cg_iters: int = 10
    """Conjugate-gradient iterations (HARL: 10)."""
    cg_damping: float = 0.1
    """Damping added to the Fisher-vector product (HARL: 0.1)."""
    line_search_steps: int = 10
    """Backtracking steps (HARL: 10)."""
    backtrack_coef: float = 0.8
    """Step shrink factor per backtracking step (HARL: 0.8)."""

    def validate(self) -> HATRPOConfig:
        super().validate()
        check_heterogeneous(self)
        check_positive_floats(self, ("kl_threshold", "cg_damping"))
        check_positive_ints(self, ("cg_iters", "line_search_steps"))
        for name in ("accept_ratio", "backtrack_coef"):
            value = getattr(self, name)
            if not 0.0 < value < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {value!r}")
        return self


def conjugate_gradient(
    hvp: Callable[[torch.Tensor], torch.Tensor], b: torch.Tensor, iters: int, tol: float = 1e-10
) -> torch.Tensor:
    """Approximately solve ``H x = b`` for a symmetric positive-definite ``H`` given as ``hvp``."""
    x = torch.zeros_like(b)
    r, p = b.clone(), b.clone()
    rr = r.dot(r)
    for _ in range(iters):
        if rr < tol:
            break
        hp = hvp(p)
        step = rr / p.dot(hp)
        x += step * p
        r -= step * hp
        rr_new = r.dot(r)
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


def gaussian_kl(
    old_mean: torch.Tensor,
    old_std: torch.Tensor,
    mean: torch.Tensor,
    std: torch.Tensor,
    mask: torch.Tensor,
) -> torch.Tensor:
    """Mean over the batch of ``KL(N(old) || N(new))`` summed over the masked action entries."""
    kl = (
        torch.log(std / old_std)
        + (old_std.square() + (old_mean - mean).square()) / (2 * std.square())
        - 0.5
    )
    return (kl * mask).sum(-1).mean()


@torch.no_grad()
def copy_into(vector: torch.Tensor, params: list[torch.Tensor]) -> None:
    """Write ``vector`` into ``params`` in place (``vector_to_parameters`` would instead make
    them views of ``vector``, whose alignment can change a matmul's rounding, so a resumed run,
    whose parameters have storage of their own, would drift from the uninterrupted one)."""
    offset = 0
    for p in params:
        p.copy_(vector[offset : offset + p.numel()].view_as(p))
        offset += p.numel()


def trust_region_step(
    actor: GaussianActor,
    obs: torch.Tensor,
    actions: torch.Tensor,
    mask: torch.Tensor,
    weights: torch.Tensor,
    old_log_prob: torch.Tensor,
    cfg: HATRPOConfig,
) -> dict[str, float]:
    """One trust-region step of ``actor`` on ``L = E[exp(log pi - old) * weights]`` (``weights``
    is the factor times the advantage); see the module docstring. Returns what happened:
    ``accepted`` (1/0), ``kl`` and ``improvement`` of the taken step (0 if rejected), ``steps``
    (backtracking steps tried)."""
    params = [p for p in actor.parameters() if p.requires_grad]
    with torch.no_grad():
        old_mean, old_std = actor.mean(obs), actor.std().expand_as(actions)

    def surrogate() -> torch.Tensor:
        log_prob = masked_log_prob(actor.distribution(obs), actions, mask)
        return (torch.exp(log_prob - old_log_prob) * weights).mean()

    def kl() -> torch.Tensor:
        return gaussian_kl(old_mean, old_std, actor.mean(obs), actor.std().expand_as(actions), mask)

    loss = surrogate()
    if not torch.isfinite(loss):
        raise FloatingPointError(f"non-finite HATRPO surrogate {float(loss)}")
    grad = parameters_to_vector(torch.autograd.grad(loss, params))
    grad_kl = parameters_to_vector(torch.autograd.grad(kl(), params, create_graph=True))

    def fvp(v: torch.Tensor) -> torch.Tensor:
        hv = torch.autograd.grad(grad_kl.dot(v), params, retain_graph=True)
        return parameters_to_vector(hv) + cfg.cg_damping * v

    direction = conjugate_gradient(fvp, grad, cfg.cg_iters)
    shs = direction.dot(fvp(direction))
    result = {"accepted": 0.0, "kl": 0.0, "improvement": 0.0, "steps": 0.0}
    if not (torch.isfinite(shs) and shs > 0):
        return result
    full_step = torch.sqrt(2 * cfg.kl_threshold / shs) * direction
    expected = grad.dot(full_step)
    old_params = parameters_to_vector(params).detach().clone()
    old_loss = loss.detach()
    fraction = 1.0
    with torch.no_grad():
        for k in range(cfg.line_search_steps):
            copy_into(old_params + fraction * full_step, params)
            improvement = surrogate() - old_loss
            new_kl = kl()
            result["steps"] = float(k + 1)
            ratio = improvement / (expected * fraction)
            if (
                torch.isfinite(improvement)
                and new_kl <= cfg.kl_threshold
                and improvement > 0
                and ratio >= cfg.accept_ratio
            ):
                result.update(accepted=1.0, kl=float(new_kl), improvement=float(improvement))
                return result
            fraction *= cfg.backtrack_coef
        copy_into(old_params, params)
    return result


# The trust-region step has no learning rate or epochs; both presets keep Table 2's
# kl_threshold 5e-3 and accept_ratio 0.5.
PRESETS = baseline_presets(HATRPOConfig)


class HATRPO(HAPPO):
    """Sequential trust-region updates with the product of earlier agents' ratios."""

    config_class = HATRPOConfig
    presets = PRESETS

    def actor_optimizers(self) -> list[torch.optim.Optimizer]:
        return []  # the trust-region step uses no optimizer

    def agent_step(
        self,
        i: int,
        batch: Batch,
        advantages: torch.Tensor,
        factor: torch.Tensor,
        generator: torch.Generator,
    ) -> dict:
        """Agent ``i``'s trust-region step on ``E[r_i * factor * A]``."""
        del generator  # full-batch step
        return trust_region_step(
            self.actor[i],
            batch.obs[:, i],
            batch.actions[:, i],
            self.act_mask[i],
            factor * advantages,
            batch.log_probs[:, i],
            self.cfg,
        )

    def step_metrics(self, infos: list[dict], ratios: torch.Tensor) -> dict:
        del ratios
        rejected = [info["agent"] for info in infos if not info["accepted"]]
        if rejected:
            log.info("HATRPO line search rejected the step of agents %s", rejected)
        return {
            "charts/linesearch_rejected": float(len(rejected)),
            "charts/linesearch_accept_rate": sum(x["accepted"] for x in infos) / len(infos),
            "losses/kl": sum(x["kl"] for x in infos) / len(infos),
        }
