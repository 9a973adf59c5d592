"""The ACPPO constraint coefficient alpha (paper section 3, eq. 14-16, 19, 20).

Every iteration the agents are visited in an order ``i_1, ..., i_n``; agent ``i_j``'s *policy
subset* is ``{i_1, ..., i_j}``. After the advantage networks have been regressed onto the new
advantage estimate (eq. 18, Algorithm 1 line 5), each sample and agent ``k`` has a change of its
local advantage

    delta_k = A_k(o_k, a_k) - A_k^target(o_k, a_k),

the target being the copy taken *before* that update (Algorithm 1, line 4). The fictitious subset
advantage is the sum of the local ones (eq. 19), so its change for agent ``i_j`` is the cumulative
sum along the order,

    dA_subset(j) = sum_{m <= j} delta_{i_m},

and the ratio ``r_j = dA_subset(j) / delta_{i_j}`` is eq. 14's finite-difference estimate of how the
subset's advantage moves with agent ``i_j``'s own. The coefficient is

- hard threshold, ACPPO-D (eq. 15): ``alpha_j = 1 if r_j > 0 else 0``;
- soft threshold, ACPPO-PS / ACPPO-HA (eq. 20): ``alpha_j = clip(exp(r_j), 1 - eps, 1 + eps)``.

Interpretations (DESIGN.md section 2):

- The printed eq. 20 has the same term in numerator and denominator (a typesetting loss); we read
  it, as eq. 14 derives it, as current minus previous: the numerator is the change of the subset
  sum, the denominator the change of the agent's own advantage.
- The first agent of the order has ``r_1 = 1`` identically, so its hard alpha is always 1 and its
  soft alpha is always ``clip(e, 1 - eps, 1 + eps) = 1 + eps``. That is what the formulas say; we
  do not special-case it.
- ``eps`` of eq. 20 is a parameter of its own; the paper prints ``1 ± epsilon`` with the same symbol
  as the PPO clip, so the trainer defaults it to the PPO clip (0.2).

Guards:

- Degenerate own change: where ``|delta_{i_j}| < tol`` (default ``1e-8``, absolute) the ratio is
  undefined - its sign-limit flips with the sign of a change that is only rounding noise - and the
  agent's update carries no consistency information: there is no local change that could disagree
  with the subset's. We return the *neutral* coefficient 1 for both thresholds (advantage used
  unscaled), i.e. the soft rule evaluated at ``r = 0`` (``exp(0) = 1``, inside the clip) and, for the
  hard rule, "no evidence of inconsistency, do not filter". Returning 0 for the hard rule would
  silently stop all policy learning whenever the advantage network stops moving (converged, or a
  zero advantage learning rate), instead of degrading towards independent PPO. ``tol`` guards the
  division only; a trainer whose advantages are large may want a larger one.
- Overflow: the ratio is clamped to ``[-ratio_clamp, ratio_clamp]`` (default 20) before ``exp``.
  For ``0 <= eps < 1 - 2e-9`` both ``ln(1 + eps)`` and ``ln(1 - eps)`` lie inside ``[-20, 20]``, so
  the clamp does not change the clipped result; it only keeps ``exp`` finite. An infinite ratio
  (finite change over a denormal one above ``tol``) clamps the same way.
- NaN is never produced from finite input: the division uses a safe denominator where the guard
  applies, and a NaN ratio (only possible from non-finite input, e.g. ``inf / inf``) is treated as
  degenerate (alpha 1).

alpha is a constant of the policy loss (eq. 21): it is computed from detached input under
``torch.no_grad`` and never carries a gradient.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import torch

__all__ = ["COEFFICIENT_MODES", "constraint_coefficient", "subset_change"]

CoefficientMode = Literal["hard", "soft"]
COEFFICIENT_MODES: tuple[str, ...] = ("hard", "soft")


def _as_order(
    order: torch.Tensor | Sequence[int], n_agents: int, device: torch.device
) -> torch.Tensor:
    order_t = torch.as_tensor(order, dtype=torch.long)
    if order_t.ndim != 1 or order_t.numel() != n_agents:
        raise ValueError(
            f"order must be a 1-D permutation of {n_agents} agent indices, got shape "
            f"{tuple(order_t.shape)}"
        )
    # Validated on the CPU copy: order is n_agents long, the check costs nothing.
    if not torch.equal(torch.sort(order_t.cpu()).values, torch.arange(n_agents)):
        raise ValueError(
            f"order must be a permutation of range({n_agents}), got {order_t.tolist()}"
        )
    return order_t.to(device)


def subset_change(delta: torch.Tensor, order: torch.Tensor | Sequence[int]) -> torch.Tensor:
    """Change of the fictitious subset advantage, eq. 19, in agent index layout.

    Args:
        delta: ``[..., n_agents]`` change of each agent's local advantage,
            ``A_k(o_k, a_k) - A_k^target(o_k, a_k)``, indexed by agent.
        order: the agent order of this iteration, a permutation of ``range(n_agents)``;
            ``order[j]`` is the agent visited at position ``j``.

    Returns:
        ``[..., n_agents]``: entry ``k`` is ``sum_{m <= j} delta[..., order[m]]`` where ``k = order[j]``.
        Detached.
    """
    delta = delta.detach()
    order_t = _as_order(order, delta.shape[-1], delta.device)
    cum_in_order = torch.cumsum(delta[..., order_t], dim=-1)
    return cum_in_order[..., torch.argsort(order_t)]


@torch.no_grad()
def constraint_coefficient(
    delta: torch.Tensor,
    order: torch.Tensor | Sequence[int],
    mode: CoefficientMode = "soft",
    eps: float = 0.2,
    tol: float = 1e-8,
    ratio_clamp: float = 20.0,
) -> torch.Tensor:
    """The constraint coefficient alpha of every sample and agent (eq. 15 or eq. 20).

    See the module docstring for the equations, the interpretations and the guards.

    Args:
        delta: ``[..., n_agents]`` change of each agent's local advantage on its own sampled
            action, ``A_k(o_k, a_k) - A_k^target(o_k, a_k)``, indexed by agent (the last axis is the
            agent index, not the order position). Any leading batch dims.
        order: this iteration's agent order, a permutation of ``range(n_agents)`` (tensor or
            sequence of ints); ``order[j]`` is agent ``i_{j+1}``.
        mode: ``"hard"`` for ACPPO-D (eq. 15), ``"soft"`` for ACPPO-PS / ACPPO-HA (eq. 20).
        eps: clip half-width of the soft threshold, ``0 <= eps < 1``. Unused by ``"hard"``.
        tol: agents whose own change satisfies ``|delta| < tol`` get the neutral alpha 1.
        ratio_clamp: the ratio is clamped to ``[-ratio_clamp, ratio_clamp]`` before ``exp``.

    Returns:
        alpha, same shape, dtype and device as ``delta``, in agent index layout (entry ``k`` is
        agent ``k``'s coefficient, whatever its position in the order). Detached, no NaN.
    """
    if mode not in COEFFICIENT_MODES:
        raise ValueError(f"mode must be one of {COEFFICIENT_MODES}, got {mode!r}")
    if not 0.0 <= eps < 1.0:
        raise ValueError(f"eps must be in [0, 1), got {eps}")
    if tol < 0.0 or ratio_clamp <= 0.0:
        raise ValueError("tol must be >= 0 and ratio_clamp > 0")
    delta = delta.detach()
    if not delta.is_floating_point():
        delta = delta.to(torch.get_default_dtype())
    order_t = _as_order(order, delta.shape[-1], delta.device)

    own = delta[..., order_t]  # delta_{i_j}, order layout
    subset = torch.cumsum(own, dim=-1)  # dA_subset(j), eq. 19
    degenerate = own.abs() < tol
    ratio = subset / torch.where(degenerate, torch.ones_like(own), own)
    degenerate = degenerate | torch.isnan(ratio)
    ratio = torch.where(degenerate, torch.zeros_like(ratio), ratio)

    if mode == "hard":
        alpha = (ratio > 0).to(delta.dtype)
        alpha = torch.where(degenerate, torch.ones_like(alpha), alpha)
    else:
        # exp(0) = 1 is inside the clip, so degenerate entries come out exactly 1 here.
        alpha = torch.exp(ratio.clamp(-ratio_clamp, ratio_clamp)).clamp(1.0 - eps, 1.0 + eps)
    return alpha[..., torch.argsort(order_t)]
