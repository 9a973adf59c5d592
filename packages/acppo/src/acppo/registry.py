"""The algorithm registry: ``--algo`` name -> model class, config class and presets.

Entries name their module and attributes as strings and import them on first use, so an
algorithm's module (and its dependencies) loads only when it is selected. Every algorithm module
exports its model class, its config class, ``PRESETS`` (``{"paper": ..., "tuned": ...}``) and
optionally ``TASK_DEFAULTS`` (per-task overrides of its tuned preset, keyed by ``env``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

ACPPO_ALGOS = ("acppo-ps", "acppo-d", "acppo-ha")


@dataclass(frozen=True)
class AlgorithmSpec:
    """Where an algorithm lives."""

    name: str
    module: str
    model: str
    config: str
    presets_attr: str = "PRESETS"
    task_defaults_attr: str = "TASK_DEFAULTS"

    def _module(self):
        return importlib.import_module(self.module)

    def model_class(self) -> type:
        return getattr(self._module(), self.model)

    def config_class(self) -> type:
        return getattr(self._module(), self.config)

    def presets(self) -> dict[str, Any]:
        return getattr(self._module(), self.presets_attr)

    def task_defaults(self) -> dict[str, dict[str, Any]]:
        return getattr(self._module(), self.task_defaults_attr, {})


ALGORITHMS: dict[str, AlgorithmSpec] = {
    # acppo.acppo re-exports ACPPOConfig, PRESETS and TASK_DEFAULTS from acppo.config.
    **{name: AlgorithmSpec(name, "acppo.acppo", "ACPPO", "ACPPOConfig") for name in ACPPO_ALGOS},
    "ippo": AlgorithmSpec("ippo", "acppo.ippo", "IPPO", "IPPOConfig"),
    "mappo": AlgorithmSpec("mappo", "acppo.mappo", "MAPPO", "MAPPOConfig"),
    "happo": AlgorithmSpec("happo", "acppo.happo", "HAPPO", "HAPPOConfig"),
    "hatrpo": AlgorithmSpec("hatrpo", "acppo.hatrpo", "HATRPO", "HATRPOConfig"),
    "maddpg": AlgorithmSpec("maddpg", "acppo.maddpg", "MADDPG", "MADDPGConfig"),
}
"""Every trainable algorithm, keyed by its ``--algo`` name."""


def algorithm(name: str) -> AlgorithmSpec:
    """The registry entry of ``name``; ValueError listing the names otherwise."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algo {name!r}; available: {sorted(ALGORITHMS)}") from None


__all__ = ["ALGORITHMS", "AlgorithmSpec", "algorithm"]
