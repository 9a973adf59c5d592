"""``matrix_game_v0``: the FACMAC continuous matrix game, PettingZoo/MPE2 style.

* ``parallel_env(**kwargs)``: the :class:`~mamujoco_pz.matrix_game.MatrixGameEnv`
  ``ParallelEnv`` (``raw_env`` is the same constructor).
* ``env(**kwargs)``: the AEC version, ``pettingzoo.utils.parallel_to_aec`` of
  ``parallel_env(**kwargs)`` (which already wraps it in
  ``OrderEnforcingWrapper``).

The keyword arguments are those of ``MatrixGameEnv``: ``variant``,
``strip_width`` and ``render_mode``. See ``MatrixGameEnv`` for the docs.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils import parallel_to_aec

from mamujoco_pz.matrix_game import MatrixGameEnv

__all__ = ["env", "parallel_env", "raw_env"]

parallel_env = MatrixGameEnv
raw_env = parallel_env


def env(**kwargs: Any) -> AECEnv:
    """The AEC matrix game: ``parallel_to_aec(parallel_env(**kwargs))``.

    ``parallel_to_aec`` already applies ``OrderEnforcingWrapper``, so it is
    not added a second time. Actions are validated (and clipped) by the
    underlying ``MatrixGameEnv`` once both agents have acted.
    """
    return parallel_to_aec(parallel_env(**kwargs))
