"""Generalised advantage estimation with time-limit bootstrapping.

The rollout layout follows the vector env's SAME_STEP auto-reset: row ``t`` holds the observation
``o_t`` the policy acted on, the reward ``r_t`` and the end flags of that step; when an episode
ended at ``t`` the row ``t + 1`` already belongs to the next episode, and the last observation of
the finished one is only in ``infos["final_obs"]``, whose value the caller passes as
``final_values[t]``.

Per step, with ``V_next`` the value of the state that followed ``o_t``:

- not ended: ``V_next = values[t + 1]`` (``next_value`` for the last row);
- truncated (time limit, or any cut that is not a terminal state): ``V_next = final_values[t]``,
  the value of the episode's real last observation, *not* of the next episode's first one;
- terminated: no bootstrap (``V_next`` counts as 0). A step that is both terminated and truncated
  is a termination: the terminal state has value 0 whatever the clock says.

``delta_t = r_t + gamma * V_next - values[t]`` and ``A_t = delta_t + gamma * lam * A_{t+1}``, the
recursion cut (``A_{t+1}`` counts as 0) at every step that ended an episode, terminated or truncated,
so no advantage leaks across an episode boundary. ``returns = advantages + values`` is the
lambda-return target of the critic.
"""

from __future__ import annotations

import torch

__all__ = ["compute_gae"]


def _flag(x: torch.Tensor, like: torch.Tensor, name: str) -> torch.Tensor:
    """A [T, N] (or already per-agent) flag/reward broadcast to ``like``'s [T, N, ...] shape."""
    x = torch.as_tensor(x, device=like.device)
    if x.shape[:2] != like.shape[:2]:
        raise ValueError(
            f"{name} must have shape {tuple(like.shape[:2])}+..., got {tuple(x.shape)}"
        )
    while x.ndim < like.ndim:
        x = x.unsqueeze(-1)
    return x


@torch.no_grad()
def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    lam: float,
    final_values: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE(gamma, lambda) over a ``[T, N]`` rollout of ``N`` parallel envs.

    See the module docstring for the exact recursion and the truncation rule.

    Args:
        rewards: ``[T, N]`` team rewards, or ``[T, N, A]`` per-agent rewards.
        values: ``[T, N]`` or per-agent ``[T, N, A]`` (any trailing dims) values ``V(o_t)``.
            ``[T, N]`` rewards and flags are broadcast over the trailing dims.
        terminated: ``[T, N]`` bool (or 0/1): the step reached a terminal state.
        truncated: ``[T, N]`` bool (or 0/1): the episode was cut at this step without a
            terminal state.
        next_value: ``values``' shape without ``T``: ``V(o_T)`` of the observation after the
            rollout (if the last step ended an episode that row is unused: terminated steps do
            not bootstrap and truncated ones use ``final_values``).
        gamma: discount factor.
        lam: GAE lambda.
        final_values: like ``values``: ``V`` of the final observation of an episode that ended at
            ``t``; read only where ``truncated & ~terminated``, any value elsewhere (NaN included).
            May be omitted only if no step is truncated.

    Returns:
        ``(advantages, returns)``, both shaped and typed like ``values``, detached;
        ``returns = advantages + values``.
    """
    values = torch.as_tensor(values).detach()
    if not values.is_floating_point():
        values = values.to(torch.get_default_dtype())
    if values.ndim < 2:
        raise ValueError(f"values must be at least [T, N], got {tuple(values.shape)}")
    n_steps = values.shape[0]
    rewards = _flag(rewards, values, "rewards").to(values.dtype)
    if rewards.shape != values.shape:
        rewards = rewards.expand_as(values)
    terminated = _flag(terminated, values, "terminated").bool()
    truncated = _flag(truncated, values, "truncated").bool()
    next_value = torch.as_tensor(next_value, device=values.device).detach().to(values.dtype)
    if next_value.shape != values.shape[1:]:
        raise ValueError(
            f"next_value must have shape {tuple(values.shape[1:])}, got {tuple(next_value.shape)}"
        )

    # A terminated step is a termination even if the time limit also fired at it.
    bootstrap_final = truncated & ~terminated
    if final_values is None:
        if bool(bootstrap_final.any()):
            raise ValueError("final_values is required when some step is truncated")
        final_values = torch.zeros_like(values)
    else:
        final_values = torch.as_tensor(final_values, device=values.device).detach().to(values.dtype)
        if final_values.shape != values.shape:
            raise ValueError(
                f"final_values must have shape {tuple(values.shape)}, got {tuple(final_values.shape)}"
            )

    following = torch.cat([values[1:], next_value.unsqueeze(0)], dim=0)  # V(o_{t+1}) if not ended
    # torch.where, not arithmetic masking: final_values may hold NaN where it is not read.
    v_next = torch.where(bootstrap_final, final_values, following)
    v_next = torch.where(terminated, torch.zeros_like(v_next), v_next)
    deltas = rewards + gamma * v_next - values
    carry = (~(terminated | truncated)).to(values.dtype) * (gamma * lam)

    advantages = torch.empty_like(values)
    last = torch.zeros_like(values[0])
    for t in range(n_steps - 1, -1, -1):
        last = deltas[t] + carry[t] * last
        advantages[t] = last
    return advantages, advantages + values
