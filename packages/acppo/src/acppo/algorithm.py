"""What the trainer needs of an algorithm: :class:`EnvSpec` in, :class:`Algorithm` out.

An algorithm is an ``nn.Module`` built from ``(cfg, spec)``. The trainer calls

- ``act(obs, state, generator, deterministic)`` each env step: actions ``[N, A, act_dim]`` (the
  trainer clips them into the action boxes) and their log-probabilities ``[N, A]`` (or ``None``
  for algorithms without a stochastic policy's log-probabilities, such as MADDPG);
- ``value(obs, state)`` for GAE, when ``on_policy`` is True: ``[N, A]`` in return units (a
  centralised critic's ``V(s)`` is repeated over agents);
- ``update(batch, order, generator)`` once per iteration, with the iteration's agent order;
  returns scalar metrics (CleanRL-style names ``losses/...``, ``charts/...``).

Each algorithm class also names its config class and presets (``config_class``, ``presets``,
``task_defaults``); :mod:`acppo.registry` lists the classes.

Checkpoints hold ``state_dict()`` (parameters and buffers), ``optimizer_state()`` and
``extra_state()`` (anything else an exact resume needs, such as a replay buffer).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from acppo.storage import Batch


@dataclass(frozen=True)
class EnvSpec:
    """Sizes of a vector env's padded per-agent tensors (see ``mamujoco_pz.array_api``)."""

    n_agents: int
    obs_dim: int
    act_dim: int
    state_dim: int
    act_mask: torch.Tensor
    """``[A, act_dim]`` bools: the real action entries of each agent."""
    act_low: torch.Tensor
    """``[A, act_dim]`` lower action bounds (0 in padding)."""
    act_high: torch.Tensor
    """``[A, act_dim]`` upper action bounds (0 in padding)."""

    @classmethod
    def from_env(cls, env: Any) -> EnvSpec:
        n, d = len(env.possible_agents), max(env.act_dims)
        low, high = np.zeros((n, d), np.float32), np.zeros((n, d), np.float32)
        for i, agent in enumerate(env.possible_agents):
            space = env.action_space(agent)
            low[i, : space.shape[0]] = space.low
            high[i, : space.shape[0]] = space.high
        return cls(
            n_agents=n,
            obs_dim=max(env.obs_dims),
            act_dim=d,
            state_dim=int(env.state_space.shape[0]),
            act_mask=torch.as_tensor(np.asarray(env.act_mask, dtype=bool)),
            act_low=torch.as_tensor(low),
            act_high=torch.as_tensor(high),
        )

    def clip(self, actions: np.ndarray) -> np.ndarray:
        """Clip padded actions ``[N, A, act_dim]`` into the action boxes."""
        return np.clip(actions, self.act_low.numpy(), self.act_high.numpy())


def make_optimizer(kind: str, params, lr: float) -> torch.optim.Optimizer:
    """``rmsprop`` or ``adam`` (PyTorch's defaults otherwise)."""
    if kind == "rmsprop":
        return torch.optim.RMSprop(params, lr=lr)
    if kind == "adam":
        return torch.optim.Adam(params, lr=lr)
    raise ValueError(f"optimizer must be 'rmsprop' or 'adam', got {kind!r}")


def minibatches(size: int, num_minibatches: int, generator: torch.Generator):
    """A random split of ``range(size)`` into ``num_minibatches`` index tensors."""
    perm = torch.randperm(size, generator=generator)
    return torch.tensor_split(perm, num_minibatches)


def gradient_step(
    optimizer: torch.optim.Optimizer, module: nn.Module, loss: torch.Tensor, max_grad_norm: float
) -> None:
    """Backward, clip the gradient norm of ``module`` and step; non-finite losses raise
    FloatingPointError (the trainer turns it into a stop with the iteration named)."""
    if not torch.isfinite(loss):
        raise FloatingPointError(f"non-finite loss {float(loss)}")
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    nn.utils.clip_grad_norm_(module.parameters(), max_grad_norm)
    optimizer.step()


class Algorithm(nn.Module):
    """Base class of every algorithm (see the module docstring for the contract)."""

    on_policy: ClassVar[bool] = True
    """Whether the trainer computes values, GAE advantages and returns for the batch."""
    config_class: ClassVar[type]
    """The algorithm's config dataclass (its ``algo`` Literal names the ``--algo`` values)."""
    presets: ClassVar[dict[str, Any]]
    """``{"paper": config, "tuned": config}``."""
    task_defaults: ClassVar[dict[str, dict[str, Any]]] = {}
    """Per-task overrides of the ``tuned`` preset, keyed by ``env``."""

    def __init__(self, cfg: Any, spec: EnvSpec) -> None:
        super().__init__()
        self.cfg = cfg
        self.spec = spec
        self.n_agents = spec.n_agents
        self.register_buffer("act_mask", spec.act_mask.to(torch.float32))

    def act(
        self,
        obs: torch.Tensor,
        state: torch.Tensor,
        generator: torch.Generator | None = None,
        deterministic: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        raise NotImplementedError

    def value(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError(f"{type(self).__name__} has no state-value function")

    def update(self, batch: Batch, order: torch.Tensor, generator: torch.Generator) -> dict:
        raise NotImplementedError

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """The optimizers to checkpoint, by name."""
        return {}

    def optimizer_state(self) -> dict:
        return {name: opt.state_dict() for name, opt in self.optimizers().items()}

    def load_optimizer_state(self, state: dict) -> None:
        for name, opt in self.optimizers().items():
            opt.load_state_dict(state[name])

    def extra_state(self) -> dict:
        """State outside parameters and optimizers that an exact resume needs."""
        return {}

    def load_extra_state(self, state: dict) -> None:
        del state


__all__ = ["Algorithm", "EnvSpec", "gradient_step", "make_optimizer", "minibatches"]
