"""Running mean/std normalisation of value targets (MAPPO's ValueNorm, PopArt without the
output-layer rescaling).

The critic regresses onto ``normalize(returns)`` and its outputs are read back with
``denormalize(v)`` for GAE. Statistics are exact over every sample seen: each batch's mean and
(population) variance are merged into the running ones with the parallel-variance formula of Chan
et al., so after any sequence of updates ``mean``/``var`` equal ``numpy.mean``/``numpy.var`` of the
concatenated batches, independently of how they were split. MAPPO uses an exponential moving average
with ``beta = 0.99999`` instead, whose horizon (~1e5 updates) is longer than a training run, i.e.
practically the same cumulative statistics; the exact merge is simpler to test and to checkpoint.

Statistics are float64 buffers (``state_dict``-able, moved by ``.to(device)``; do not call
``.float()`` / ``.half()`` on the module, which would cast them). ``normalize``/``denormalize``
return the input's dtype.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from acppo.networks import derived_tensors

__all__ = ["ValueNorm"]


class ValueNorm(nn.Module):
    """Running mean/variance normaliser.

    Args:
        shape: trailing shape of one sample's statistics: ``()`` (default) pools every element of
            the input; e.g. ``(n_agents,)`` keeps per-agent statistics over ``[..., n_agents]``
            inputs.
        min_var: floor of the variance used to scale (MAPPO's 1e-2): a near-constant target does
            not get blown up. The stored ``var`` is the exact one.
    """

    mean: torch.Tensor
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self, shape: Sequence[int] = (), min_var: float = 1e-2):
        super().__init__()
        if min_var <= 0:
            raise ValueError(f"min_var must be > 0, got {min_var}")
        self.shape = tuple(int(s) for s in shape)
        self.min_var = float(min_var)
        self.register_buffer("mean", torch.zeros(self.shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(self.shape, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    def _check(self, x: torch.Tensor) -> None:
        k = len(self.shape)
        if x.ndim < k or tuple(x.shape[x.ndim - k :]) != self.shape:
            raise ValueError(f"input must end with shape {self.shape}, got {tuple(x.shape)}")

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge a batch ``[..., *shape]`` (all leading elements are samples) into the stats."""
        x = torch.as_tensor(x).detach()
        self._check(x)
        flat = x.to(self.mean.device, torch.float64).reshape(-1, *self.shape)
        m = flat.shape[0]
        if m == 0:
            return
        b_mean = flat.mean(0)
        b_var = flat.var(0, unbiased=False)
        n = self.count
        tot = n + m
        d = b_mean - self.mean
        # Chan et al.: M2 = M2_a + M2_b + d^2 * n_a * n_b / n. With n = 0 this is the batch's own
        # statistics, so the initial mean 0 / var 1 never leak in.
        m2 = self.var * n + b_var * m + d.square() * (n * m / tot)
        self.mean.add_(d * (m / tot))
        self.var.copy_(m2 / tot)
        self.count.fill_(tot)

    @property
    def std(self) -> torch.Tensor:
        """The scale used: ``sqrt(max(var, min_var))`` (float64)."""
        return self.var.clamp(min=self.min_var).sqrt()

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """``(x - mean) / std`` in ``x``'s dtype; identity-like (std 1) before any update."""
        self._check(x)
        return ((x - self.mean.to(x.dtype)) / self.std.to(x.dtype)).to(x.dtype)

    def denormalize(self, y: torch.Tensor) -> torch.Tensor:
        """``y * std + mean``, the inverse of :meth:`normalize`."""
        self._check(y)
        std, mean = derived_tensors(self, f"stats_{y.dtype}", lambda: self._stats(y.dtype))
        return (y * std).add_(mean).to(y.dtype)

    def _stats(self, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
        return self.std.to(dtype), self.mean.to(dtype)

    def extra_repr(self) -> str:
        return f"shape={self.shape}, min_var={self.min_var}"
