"""Rollout storage: per-step buffers of one iteration, flattened into a :class:`Batch`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

_ALIGN = 64
"""Bytes: the CPU allocator's alignment of a fresh tensor. MKL's matmul can round a row
differently when its input starts at another alignment, so the rollout feeds the networks
step slices that start where a fresh tensor would (same values as before, bit for bit)."""


@dataclass
class Batch:
    """One iteration's samples, flattened over time and envs: ``B = T * N``.

    ``values``, ``advantages`` and ``returns`` are filled for on-policy algorithms (GAE with
    time-limit bootstrapping); ``next_obs`` and ``next_states`` are the observations after each
    step, the final ones of an episode where it ended (not the next episode's first).
    """

    obs: torch.Tensor  # [B, A, obs_dim]
    actions: torch.Tensor  # [B, A, act_dim] (as sampled, before clipping to the action box)
    log_probs: torch.Tensor | None  # [B, A]
    advantages: torch.Tensor | None = None  # [B, A] (GAE)
    returns: torch.Tensor | None = None  # [B, A]
    values: torch.Tensor | None = None  # [B, A] (the critic's, at collection)
    states: torch.Tensor | None = None  # [B, state_dim]
    rewards: torch.Tensor | None = None  # [B] (team reward)
    terminated: torch.Tensor | None = None  # [B] bool (truncation is not termination)
    next_obs: torch.Tensor | None = None  # [B, A, obs_dim]
    next_states: torch.Tensor | None = None  # [B, state_dim]

    def __len__(self) -> int:
        return len(self.obs)


def aligned_steps(t_len: int, shape: tuple[int, ...]) -> torch.Tensor:
    """A zero float32 ``[t_len, *shape]`` tensor whose every step ``[i]`` is contiguous and
    starts :data:`_ALIGN`-byte aligned (steps padded apart where ``shape`` is not a multiple)."""
    size, per = math.prod(shape), _ALIGN // 4
    stride = -(-size // per) * per
    if stride == size:
        return torch.zeros((t_len, *shape))
    return torch.zeros((t_len, stride))[:, :size].unflatten(1, shape)


def is_aligned(x: torch.Tensor) -> bool:
    """Whether ``x`` starts where a fresh tensor would (see :data:`_ALIGN`)."""
    return x.data_ptr() % _ALIGN == 0


class RolloutBuffer:
    """Preallocated ``[T, N, ...]`` tensors of one rollout.

    ``obs`` and ``states`` have ``T + 1`` steps, each aligned (:func:`aligned_steps`): step
    ``t`` is what the policy acted on at ``t``, step ``T`` what followed the last step, so the
    collector writes each observation once and ``next_obs`` is filled from them at the end.
    """

    def __init__(
        self, t_len: int, n_envs: int, n_agents: int, obs_dim: int, act_dim: int, state_dim: int
    ):
        t, n, a = t_len, n_envs, n_agents
        self.obs = aligned_steps(t + 1, (n, a, obs_dim))
        self.states = aligned_steps(t + 1, (n, state_dim))
        self.actions = torch.zeros((t, n, a, act_dim))
        self.log_probs = torch.zeros((t, n, a))
        self.values = torch.zeros((t, n, a))
        self.final_values = torch.zeros((t, n, a))
        self.rewards = torch.zeros((t, n))
        self.terminated = torch.zeros((t, n), dtype=torch.bool)
        self.truncated = torch.zeros((t, n), dtype=torch.bool)
        self.next_obs = torch.zeros((t, n, a, obs_dim))
        self.next_states = torch.zeros((t, n, state_dim))

    def flatten(
        self,
        advantages: torch.Tensor | None,
        returns: torch.Tensor | None,
        on_policy: bool,
    ) -> Batch:
        t, n, a = self.log_probs.shape
        b = t * n

        def flat(x: torch.Tensor) -> torch.Tensor:
            return x[:t].reshape(b, *x.shape[2:])  # a copy where the steps are padded apart

        return Batch(
            obs=flat(self.obs),
            actions=flat(self.actions),
            log_probs=flat(self.log_probs) if on_policy else None,
            advantages=None if advantages is None else flat(advantages).float(),
            returns=None if returns is None else flat(returns).float(),
            values=flat(self.values) if on_policy else None,
            states=flat(self.states),
            rewards=flat(self.rewards),
            terminated=flat(self.terminated),
            next_obs=flat(self.next_obs),
            next_states=flat(self.next_states),
        )


__all__ = ["Batch", "RolloutBuffer", "aligned_steps", "is_aligned"]
