"""Networks of the trainers: MLPs, the Gaussian actor, the value and advantage networks.

Multi-agent layout: per-agent inputs are ``[..., n_agents, features]`` (the agent axis is the one
before the features, any batch dims in front) and outputs keep it. Two ways to give every agent
its network (``sharing``):

- ``"shared"`` (ACPPO-PS / -D, MAPPO, IPPO): one set of weights for all agents; with ``agent_id``
  a one-hot agent id is appended to the input so the shared network can still tell agents apart.
- ``"heterogeneous"`` (ACPPO-HA, HAPPO, HATRPO): one set of weights per agent, held stacked in
  :class:`BatchedLinear` layers (``[n_agents, in, out]``), so all agents' networks run as one
  batched matmul per layer and are updated together, not in a Python loop over agents.

``n_agents=None`` builds a plain network without an agent axis (e.g. a centralised critic on the
state).

Initialisation follows MAPPO/HARL: orthogonal weights, zero biases, hidden gain
``nn.init.calculate_gain(activation)`` and a configurable last-layer gain (0.01 for the actor mean,
1 for values).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Literal

import torch
from torch import nn
from torch.distributions import Normal

__all__ = [
    "ACTIVATIONS",
    "SHARING_MODES",
    "AdvantageNet",
    "AgentMLP",
    "BatchedLinear",
    "GaussianActor",
    "PerAgentActors",
    "ValueNet",
    "append_agent_id",
    "make_mlp",
]

ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh}
Sharing = Literal["shared", "heterogeneous"]
SHARING_MODES: tuple[str, ...] = ("shared", "heterogeneous")


_FROZEN: dict[tuple[int, str], tuple[object, object]] | None = None


@contextlib.contextmanager
def frozen_weights() -> Iterator[None]:
    """A block in which no network's weights change (a rollout, an evaluation): tensors that
    :func:`derived_tensors` derives from the weights are computed once in it and reused.

    Rollouts call the networks once per env step with a handful of rows, where a few tensor ops
    that depend only on the weights (slices, transposes, the std's sigmoid, dtype casts) cost as
    much as the forward pass. Same ops, same values: the outputs are bit-identical to those
    outside the block. Changing weights inside the block is not detected (their version
    counters would not do: fused and foreach optimisers update parameters without bumping
    them). Blocks nest; the cache is dropped when the outermost one ends. The block is
    process-wide: a thread that updates weights while another one collects must not use it.
    """
    global _FROZEN
    outer = _FROZEN
    if outer is None:
        _FROZEN = {}
    try:
        yield
    finally:
        _FROZEN = outer


def derived_tensors(owner: object, key: str, compute: Callable[[], Any]) -> Any:
    """``compute()``; inside :func:`frozen_weights` and without gradients, computed once per
    ``(owner, key)`` for the block. With gradients enabled it always runs, so the update's
    autograd graph is unchanged."""
    cache = _FROZEN
    if cache is None or torch.is_grad_enabled():
        return compute()
    hit = cache.get((id(owner), key))
    if hit is not None and hit[0] is owner:
        return hit[1]
    value = compute()
    cache[(id(owner), key)] = (owner, value)  # the owner is kept alive: its id stays unique
    return value


def _check_activation(activation: str) -> None:
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")


def append_agent_id(x: torch.Tensor, n_agents: int | None = None) -> torch.Tensor:
    """Append a one-hot agent id to per-agent features.

    Args:
        x: ``[..., n_agents, features]``.
        n_agents: checked against ``x.shape[-2]`` if given.

    Returns:
        ``[..., n_agents, features + n_agents]``; agent ``k``'s row ends with ``e_k``.
    """
    if x.ndim < 2:
        raise ValueError(f"x must be [..., n_agents, features], got {tuple(x.shape)}")
    n = x.shape[-2]
    if n_agents is not None and n != n_agents:
        raise ValueError(f"x has {n} agents on axis -2, expected {n_agents}")
    eye = torch.eye(n, dtype=x.dtype, device=x.device)
    return torch.cat([x, eye.expand(*x.shape[:-2], n, n)], dim=-1)


class BatchedLinear(nn.Module):
    """``n_agents`` independent linear layers evaluated in one batched matmul.

    ``y[..., k, :] = x[..., k, :] @ weight[k] + bias[k]``: agent ``k``'s layer is
    ``nn.Linear(in_features, out_features)`` with ``weight = self.weight[k].T`` and
    ``bias = self.bias[k]``.

    Args:
        n_agents: number of independent layers.
        in_features, out_features: as ``nn.Linear``.
        gain: orthogonal-init gain; each agent's ``[out, in]`` matrix is initialised like an
            ``nn.Linear`` weight with ``nn.init.orthogonal_``. Biases start at 0.
    """

    def __init__(self, n_agents: int, in_features: int, out_features: int, gain: float = 1.0):
        super().__init__()
        self.n_agents = n_agents
        self.in_features = in_features
        self.out_features = out_features
        self.weight = nn.Parameter(torch.empty(n_agents, in_features, out_features))
        self.bias = nn.Parameter(torch.zeros(n_agents, out_features))
        self.reset_parameters(gain)

    @torch.no_grad()
    def reset_parameters(self, gain: float = 1.0) -> None:
        for k in range(self.n_agents):  # init only, once
            w = torch.empty(self.out_features, self.in_features)
            nn.init.orthogonal_(w, gain=gain)
            self.weight[k].copy_(w.T)
        self.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[..., n_agents, in_features]`` -> ``[..., n_agents, out_features]``."""
        if x.ndim < 2 or x.shape[-2] != self.n_agents or x.shape[-1] != self.in_features:
            raise ValueError(
                f"expected [..., {self.n_agents}, {self.in_features}], got {tuple(x.shape)}"
            )
        lead = x.shape[:-2]
        xa = x.movedim(-2, 0).reshape(self.n_agents, -1, self.in_features)
        y = torch.baddbmm(self.bias.unsqueeze(1), xa, self.weight)
        return y.reshape(self.n_agents, *lead, self.out_features).movedim(0, -2)

    def extra_repr(self) -> str:
        return f"n_agents={self.n_agents}, in={self.in_features}, out={self.out_features}"


def make_mlp(
    in_dim: int,
    out_dim: int,
    hidden_sizes: Sequence[int] = (64,),
    activation: str = "relu",
    gain: float | None = None,
    last_gain: float = 1.0,
    n_agents: int | None = None,
) -> nn.Sequential:
    """An MLP ``in_dim -> hidden_sizes... -> out_dim``, orthogonally initialised.

    Args:
        in_dim, out_dim: input and output features.
        hidden_sizes: widths of the hidden layers (paper Table 1: one layer of 64).
        activation: ``"relu"`` (paper) or ``"tanh"``, after every hidden layer, not the output.
        gain: hidden-layer init gain; ``None`` is ``nn.init.calculate_gain(activation)``.
        last_gain: output-layer init gain.
        n_agents: ``None`` builds ``nn.Linear`` layers (any batch dims); an int builds
            :class:`BatchedLinear` layers, one independent MLP per agent on
            ``[..., n_agents, in_dim]`` inputs.
    """
    _check_activation(activation)
    if gain is None:
        gain = nn.init.calculate_gain(activation)
    sizes = [in_dim, *hidden_sizes, out_dim]
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        is_last = i == len(sizes) - 2
        g = last_gain if is_last else gain
        if n_agents is None:
            layer = nn.Linear(fan_in, fan_out)
            nn.init.orthogonal_(layer.weight, gain=g)
            nn.init.zeros_(layer.bias)
        else:
            layer = BatchedLinear(n_agents, fan_in, fan_out, gain=g)
        layers.append(layer)
        if not is_last:
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


class AgentMLP(nn.Module):
    """An MLP per agent, shared or heterogeneous (see the module docstring).

    Args:
        in_dim: per-agent input features (without the agent id).
        out_dim: per-agent output features.
        n_agents: number of agents, or ``None`` for a plain network without an agent axis.
        sharing: ``"shared"`` or ``"heterogeneous"``; ignored when ``n_agents`` is ``None``.
        agent_id: append a one-hot agent id to the input (``"shared"`` only: heterogeneous
            networks already know which agent they are).
        hidden_sizes, activation, gain, last_gain: as :func:`make_mlp`.
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        n_agents: int | None = None,
        sharing: Sharing = "shared",
        hidden_sizes: Sequence[int] = (64,),
        activation: str = "relu",
        gain: float | None = None,
        last_gain: float = 1.0,
        agent_id: bool = True,
    ):
        super().__init__()
        if sharing not in SHARING_MODES:
            raise ValueError(f"sharing must be one of {SHARING_MODES}, got {sharing!r}")
        self.n_agents = n_agents
        self.sharing = sharing
        self.in_dim = in_dim
        self.out_dim = out_dim
        self.agent_id = n_agents is not None and sharing == "shared" and agent_id
        net_in = in_dim + (n_agents if self.agent_id else 0)
        batched = n_agents if (n_agents is not None and sharing == "heterogeneous") else None
        self.net = make_mlp(net_in, out_dim, hidden_sizes, activation, gain, last_gain, batched)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[..., n_agents, in_dim]`` -> ``[..., n_agents, out_dim]`` (no agent axis if
        ``n_agents`` is ``None``)."""
        if x.shape[-1] != self.in_dim:
            raise ValueError(f"expected {self.in_dim} input features, got {tuple(x.shape)}")
        if self.n_agents is not None and (x.ndim < 2 or x.shape[-2] != self.n_agents):
            raise ValueError(
                f"expected [..., {self.n_agents}, {self.in_dim}], got {tuple(x.shape)}"
            )
        if self.agent_id:
            # Same function as self.net(append_agent_id(x)): the one-hot columns of the first
            # layer's weight act as a per-agent bias, so the id costs nothing per sample (with
            # the concatenation, the first matmul widens with the number of agents).
            first, *rest = self.net  # (slicing a Sequential builds a new one on every call)
            w_obs, bias = derived_tensors(self, "first_layer", self._first_layer)
            h = nn.functional.linear(x, w_obs).add_(bias)
            for layer in rest:
                h = layer(h)
            return h
        return self.net(x)

    def _first_layer(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The first layer's observation weights and its per-agent bias ``[n_agents, hidden]``.

        The weights are copied contiguous: a matmul with the strided slice is ~3x slower on
        rollout-sized inputs (same values)."""
        first = self.net[0]
        w = first.weight
        return w[:, : self.in_dim].contiguous(), first.bias + w[:, self.in_dim :].T


class GaussianActor(nn.Module):
    """Diagonal Gaussian policy with a state-independent std (HARL's ``DiagGaussian``).

    ``mean = MLP(obs)`` and ``std = sigmoid(log_std / std_x_coef) * std_y_coef`` (paper Table 1:
    ``std_x_coef = 1``, ``std_y_coef = 0.5``), so the std stays in ``(0, std_y_coef)``. ``log_std``
    is a parameter of shape ``[act_dim]`` (shared or single network) or ``[n_agents, act_dim]``
    (heterogeneous), initialised to ``std_x_coef`` as HARL does (std ``sigmoid(1) * 0.5 ~ 0.366``).
    Actions are unbounded; clipping to the action box is the env adapter's job.

    Args:
        obs_dim, act_dim: per-agent observation and action sizes (padded sizes for
            heterogeneous agents; mask in the loss).
        n_agents, sharing, hidden_sizes, activation, agent_id: as :class:`AgentMLP`.
        std_x_coef, std_y_coef: the std parameterisation above.
        log_std_init: initial ``log_std``; ``None`` is ``std_x_coef``.
        mean_gain: init gain of the mean's output layer (0.01 as MAPPO/HARL: near-zero
            initial means).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        n_agents: int | None = None,
        sharing: Sharing = "shared",
        hidden_sizes: Sequence[int] = (64,),
        activation: str = "relu",
        agent_id: bool = True,
        std_x_coef: float = 1.0,
        std_y_coef: float = 0.5,
        log_std_init: float | None = None,
        mean_gain: float = 0.01,
    ):
        super().__init__()
        if std_x_coef <= 0 or std_y_coef <= 0:
            raise ValueError("std_x_coef and std_y_coef must be > 0")
        self.std_x_coef = float(std_x_coef)
        self.std_y_coef = float(std_y_coef)
        self.body = AgentMLP(
            obs_dim,
            act_dim,
            n_agents,
            sharing,
            hidden_sizes,
            activation,
            last_gain=mean_gain,
            agent_id=agent_id,
        )
        per_agent = n_agents is not None and sharing == "heterogeneous"
        shape = (n_agents, act_dim) if per_agent else (act_dim,)
        init = self.std_x_coef if log_std_init is None else float(log_std_init)
        self.log_std = nn.Parameter(torch.full(shape, init))

    def std(self) -> torch.Tensor:
        """``sigmoid(log_std / std_x_coef) * std_y_coef``, shaped like ``log_std``."""
        return derived_tensors(self, "std", self._std)

    def _std(self) -> torch.Tensor:
        return torch.sigmoid(self.log_std / self.std_x_coef) * self.std_y_coef

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic action: the Gaussian's mean, ``[..., (n_agents,) act_dim]``."""
        return self.body(obs)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mean(obs)

    def distribution(self, obs: torch.Tensor) -> Normal:
        """``Normal(mean, std)`` with independent action dims (batch shape includes act_dim;
        :func:`acppo.policy.masked_log_prob_entropy` sums over the real ones)."""
        mean = self.body(obs)
        # validate_args=False: the std is positive by construction; the checks cost ~10% of an
        # update of small networks.
        return Normal(mean, self.std().expand_as(mean), validate_args=False)


class PerAgentActors(nn.Module):
    """One single-agent :class:`GaussianActor` per agent, for sequential updates in which each
    agent has its own optimizer; ``mean``/``std`` give the ``[..., A, act_dim]`` stacks like a
    multi-agent actor. Keyword args as :class:`GaussianActor`."""

    def __init__(self, n_agents: int, obs_dim: int, act_dim: int, **kwargs: Any) -> None:
        super().__init__()
        self.actors = nn.ModuleList(
            GaussianActor(obs_dim, act_dim, None, **kwargs) for _ in range(n_agents)
        )

    def __len__(self) -> int:
        return len(self.actors)

    def __getitem__(self, i: int) -> GaussianActor:
        return self.actors[i]

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.stack([a.mean(obs[..., i, :]) for i, a in enumerate(self.actors)], dim=-2)

    def std(self) -> torch.Tensor:
        return torch.stack([a.std() for a in self.actors])


class ValueNet(nn.Module):
    """State-value network ``V(o) -> scalar``: ``[..., (n_agents,) obs_dim] -> [..., (n_agents)]``.

    Args as :class:`AgentMLP`; the output layer's init gain is ``last_gain`` (default 1).
    """

    def __init__(
        self,
        obs_dim: int,
        n_agents: int | None = None,
        sharing: Sharing = "shared",
        hidden_sizes: Sequence[int] = (64,),
        activation: str = "relu",
        agent_id: bool = True,
        last_gain: float = 1.0,
    ):
        super().__init__()
        self.body = AgentMLP(
            obs_dim,
            1,
            n_agents,
            sharing,
            hidden_sizes,
            activation,
            last_gain=last_gain,
            agent_id=agent_id,
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(obs).squeeze(-1)


class AdvantageNet(ValueNet):
    """Local advantage network ``A(x, a) -> scalar``: a :class:`ValueNet` on ``concat(x, a)``
    (paper eq. 18; ``x`` is an agent's observation or the state).

    ``forward(x [..., (n_agents,) in_dim], actions [..., (n_agents,) act_dim])`` returns
    ``[..., (n_agents)]``; the other args as :class:`ValueNet`.
    """

    def __init__(self, in_dim: int, act_dim: int, *args: Any, **kwargs: Any):
        super().__init__(in_dim + act_dim, *args, **kwargs)
        self.in_dim, self.act_dim = in_dim, act_dim

    def forward(self, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] != self.in_dim or actions.shape[-1] != self.act_dim:
            raise ValueError(
                f"expected inputs [..., {self.in_dim}] and actions [..., {self.act_dim}], got "
                f"{tuple(x.shape)} and {tuple(actions.shape)}"
            )
        return super().forward(torch.cat([x, actions], dim=-1))
