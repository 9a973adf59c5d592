"""The tasks a run can train on, and their vector envs: what a config's ``env`` names.

Three kinds of ``env``: a mamujoco_pz robot scenario (``HalfCheetah``, ``Ant``, ...: the fast
batched vector env, partitioned by ``agent_conf``), the continuous matrix game
(:data:`MATRIX_GAME`) and any PettingZoo ``ParallelEnv`` factory named ``module:callable`` (the
generic vector adapter). Everything that depends on the kind asks this module.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import mamujoco_pz
from mamujoco_pz import matrix_game_v0

__all__ = [
    "MATRIX_GAME",
    "env_factory",
    "env_state",
    "is_robot",
    "make_env",
    "make_render_env",
    "task_label",
]

MATRIX_GAME = "matrix_game"
"""The ``env`` name of the continuous matrix game."""


def is_robot(env: str) -> bool:
    """Whether ``env`` names a mamujoco_pz robot scenario (partitioned by ``agent_conf``)."""
    return env != MATRIX_GAME and ":" not in env


def task_label(cfg: Any, sep: str = " ") -> str:
    """``"HalfCheetah 6x1"`` for a robot (``sep`` between scenario and partition), else the
    ``env`` itself."""
    return f"{cfg.env}{sep}{cfg.agent_conf}" if is_robot(cfg.env) else cfg.env


def make_env(cfg: Any, num_envs: int | None = None):
    """The vector env of the task (``cfg.num_envs`` copies unless ``num_envs`` is given)."""
    n = cfg.num_envs if num_envs is None else num_envs
    if cfg.env == MATRIX_GAME:
        return mamujoco_pz.vectorize(matrix_game_v0.parallel_env, n)
    if ":" in cfg.env:
        return mamujoco_pz.vectorize(env_factory(cfg.env), n)
    return mamujoco_pz.vector_env(**_robot_task(cfg), num_envs=n, num_threads=cfg.num_threads)


def make_render_env(cfg: Any, render_mode: str = "rgb_array") -> tuple[Any, str | None]:
    """``(env, None)``: one ``ParallelEnv`` of a robot task that renders; ``(None, why)`` for
    tasks without a picture (the matrix game, entry points)."""
    if cfg.env == MATRIX_GAME:
        return None, "the matrix game has no picture to record"
    if not is_robot(cfg.env):
        return None, f"env {cfg.env!r} is not a mamujoco_pz robot: no picture to record"
    return mamujoco_pz.parallel_env(**_robot_task(cfg), render_mode=render_mode), None


def _robot_task(cfg: Any) -> dict[str, Any]:
    """The task arguments of ``mamujoco_pz.parallel_env`` and ``vector_env``."""
    return dict(
        scenario=cfg.env,
        agent_conf=cfg.agent_conf,
        agent_obsk=cfg.agent_obsk,
        max_cycles=cfg.max_cycles,
    )


def env_factory(entry_point: str) -> Callable[[], Any]:
    """The callable named by ``"module:attribute"`` (e.g. ``"mamujoco_pz.matrix_game_v0:
    parallel_env"``), which must build a new PettingZoo ``ParallelEnv`` when called without
    arguments; a ValueError names ``env`` and what is wrong."""
    module_name, _, attribute = entry_point.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"env {entry_point!r} must be 'module:callable' for a ParallelEnv")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"env {entry_point!r}: cannot import {module_name!r} ({err})") from err
    factory: Any = module
    for part in attribute.split("."):
        factory = getattr(factory, part, None)
        if factory is None:
            raise ValueError(f"env {entry_point!r}: {module_name!r} has no {attribute!r}")
    if not callable(factory):
        raise ValueError(f"env {entry_point!r}: {attribute!r} is not callable")
    return factory


def env_state(env: Any) -> tuple[Any, str | None]:
    """``(env.get_state(), None)``, or ``(None, why)`` for an env that cannot save its state
    (no ``get_state``, or one that raises ``TypeError``, as the generic adapter does for
    instances that do not pickle). A run of such an env can only restart, not resume."""
    if not hasattr(env, "get_state"):
        return None, f"{type(env).__name__} has no get_state"
    try:
        return env.get_state(), None
    except TypeError as err:
        return None, str(err)
