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
from typing import ClassVar, Literal

import torch
from torch.nn.utils import parameters_to_vector, vector_to_parameters

from acppo.config import check_positive_floats, check_positive_ints
from acppo.happo import HAPPO, HAPPOConfig, update_factor
from acppo.ippo import TASK_DEFAULTS, baseline_presets
from acppo.networks import GaussianActor
from acppo.storage import Batch

__all__ = [
    "HATRPO",
    "PRESETS",
    "TASK_DEFAULTS",
    "HATRPOConfig",
    "conjugate_gradient",
    "gaussian_kl",
    "trust_region_step",
]

log = logging.getLogger(__name__)


@dataclass
class HATRPOConfig(HAPPOConfig):
    """A HATRPO run (``actor_lr``, ``ppo_epochs``, ``clip_eps`` and ``entropy_coef`` are unused:
    the actor step is the trust-region step)."""

    ALGOS: ClassVar[tuple[str, ...]] = ("hatrpo",)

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
        dist = actor.distribution(obs)
        log_prob = (dist.log_prob(actions) * mask).sum(-1)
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
            vector_to_parameters(old_params + fraction * full_step, params)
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
        vector_to_parameters(old_params, params)
    return result


class HATRPO(HAPPO):
    """Sequential trust-region updates with the product of earlier agents' ratios."""

    def policy_update(
        self,
        batch: Batch,
        advantages: torch.Tensor,
        order: torch.Tensor,
        generator: torch.Generator,
    ) -> dict:
        cfg = self.cfg
        factor = torch.ones(len(batch))
        self.last_factors = []
        accepted, kls, rejected_agents = [], [], []
        for i in order.tolist():
            self.last_factors.append(factor)
            old = batch.log_probs[:, i]
            info = trust_region_step(
                self.actor[i],
                batch.obs[:, i],
                batch.actions[:, i],
                self.act_mask[i],
                factor * advantages[:, i],
                old,
                cfg,
            )
            accepted.append(info["accepted"])
            kls.append(info["kl"])
            if not info["accepted"]:
                rejected_agents.append(i)
            with torch.no_grad():
                new, _ = self.agent_log_prob_entropy(i, batch.obs, batch.actions)
            factor = update_factor(factor, new, old)
        if rejected_agents:
            log.info("HATRPO line search rejected the step of agents %s", rejected_agents)
        return {
            "charts/linesearch_rejected": float(len(rejected_agents)),
            "charts/linesearch_accept_rate": sum(accepted) / len(accepted),
            "losses/kl": sum(kls) / len(kls),
            "charts/factor_mean": float(factor.mean()),
            "charts/factor_max": float(factor.max()),
        }

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"critic": self.critic_opt}  # the actors' steps use no optimizer state


# The trust-region step has no learning rate or epochs (those fields are unused); both presets keep
# Table 2's kl_threshold 5e-3 and accept_ratio 0.5.
PRESETS = baseline_presets(HATRPOConfig)
