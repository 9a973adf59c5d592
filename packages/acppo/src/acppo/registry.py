"""The algorithm registry: ``--algo`` name -> model class, config class and presets.

The registry lists model classes; each names its config class and presets
(:class:`acppo.algorithm.Algorithm`'s ``config_class``, ``presets``, ``task_defaults``), and a
config class names the algorithms it serves once, as the ``Literal`` of its ``algo`` field. So
adding an algorithm is a module with those three and one line in :data:`MODELS`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import torch

from acppo.acppo import ACPPO
from acppo.algorithm import Algorithm, EnvSpec
from acppo.config import TrainConfig
from acppo.happo import HAPPO
from acppo.hatrpo import HATRPO
from acppo.ippo import IPPO
from acppo.maddpg import MADDPG
from acppo.mappo import MAPPO

MODELS: tuple[type[Algorithm], ...] = (ACPPO, IPPO, MAPPO, HAPPO, HATRPO, MADDPG)
"""Every trainable algorithm's model class."""


@dataclass(frozen=True)
class AlgorithmSpec:
    """An algorithm: its ``--algo`` name and model class (which names config and presets)."""

    name: str
    model: type[Algorithm]

    def model_class(self) -> type[Algorithm]:
        return self.model

    def config_class(self) -> type[TrainConfig]:
        return self.model.config_class

    def presets(self) -> dict[str, Any]:
        return self.model.presets

    def task_defaults(self) -> dict[str, dict[str, Any]]:
        return self.model.task_defaults


ALGORITHMS: dict[str, AlgorithmSpec] = {
    name: AlgorithmSpec(name, model) for model in MODELS for name in model.config_class.algos()
}
"""Every trainable algorithm, keyed by its ``--algo`` name."""


def algorithm(name: str) -> AlgorithmSpec:
    """The registry entry of ``name``; ValueError listing the names otherwise."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algo {name!r}; available: {sorted(ALGORITHMS)}") from None


def check_config(cfg: TrainConfig) -> AlgorithmSpec:
    """Validate ``cfg`` (ValueError naming the bad field) and check it is its algorithm's
    config class; returns the algorithm's entry."""
    entry = algorithm(cfg.algo)
    cfg.validate()
    if not isinstance(cfg, entry.config_class()):
        raise ValueError(
            f"algo {cfg.algo!r} needs a {entry.config_class().__name__}, got a "
            f"{type(cfg).__name__}; build it with acppo.registry.preset(..., algo={cfg.algo!r})"
        )
    return entry


def build_model(cfg: TrainConfig, spec: EnvSpec) -> Algorithm:
    """``cfg``'s algorithm for an env of ``spec``, its weights drawn from ``cfg.seed``."""
    entry = check_config(cfg)
    torch.manual_seed(cfg.seed)
    return entry.model_class()(cfg, spec)


def preset(name: str, **overrides: object) -> TrainConfig:
    """A copy of preset ``name`` ("paper" or "tuned") of ``overrides["algo"]`` (default
    ``acppo-ps``), with fields overridden.

    For ``tuned``, the algorithm's per-task defaults for the requested ``env`` (the override,
    else the preset's) are applied first, then ``overrides``.
    """
    spec = algorithm(str(overrides.get("algo", "acppo-ps")))
    presets = spec.presets()
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; available: {sorted(presets)}")
    base = dataclasses.replace(presets[name], algo=spec.name)
    fields = {f.name for f in dataclasses.fields(base)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(
            f"{type(base).__name__} ({spec.name}) has no field(s) {unknown}; see --help"
        )
    if name == "tuned":
        env = overrides.get("env", base.env)
        task = spec.task_defaults().get(str(env), {})
        # Per-task defaults of the family; fields this algorithm does not have do not apply.
        overrides = {**{k: v for k, v in task.items() if k in fields}, **overrides}
    return dataclasses.replace(base, **overrides)


__all__ = [
    "ALGORITHMS",
    "MODELS",
    "AlgorithmSpec",
    "algorithm",
    "build_model",
    "check_config",
    "preset",
]
