"""Multi-Agent MuJoCo, PettingZoo style: ``parallel_env``, ``raw_env`` and the AEC ``env``.

Swap ``from gymnasium_robotics import mamujoco_v1`` for ``from mamujoco_pz import mamujoco_v0``:
the constructor takes the same arguments (see :class:`~mamujoco_pz.mamujoco.MaMuJoCoEnv`).
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from mamujoco_pz.mamujoco import MaMuJoCoEnv, parallel_env

raw_env = MaMuJoCoEnv


def env(*args: Any, **kwargs: Any) -> AECEnv:
    """The AEC version (agents act in turn; the step happens when the last one has acted)."""
    return parallel_to_aec(parallel_env(*args, **kwargs))


__all__ = ["env", "parallel_env", "raw_env"]
