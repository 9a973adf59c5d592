"""ACPPO and its baselines on PettingZoo ParallelEnvs.

Start with :class:`acppo.trainer.Trainer` and :func:`acppo.registry.preset`::

    from acppo.registry import preset
    from acppo.trainer import Trainer

    Trainer(preset("tuned", algo="acppo-ps", env="HalfCheetah", agent_conf="6x1")).train()

The README's Layout section maps the modules.
"""

__version__ = "0.1.0"
