"""ACPPO trainer package (the trainer loop lands with the trainer issue).

Building blocks so far: :mod:`acppo.coefficient` (the constraint coefficient alpha, eq. 15/19/20),
:mod:`acppo.gae` (GAE with time-limit bootstrapping), :mod:`acppo.networks` (MLPs, Gaussian actor,
value and advantage networks, shared or per-agent batched weights) and :mod:`acppo.normalization`
(running value normaliser).
"""

__version__ = "0.0.1"
