"""PettingZoo registry ids for every built-in task: ``pettingzoo.make("parallel", id)``.

Ids are ``mamujoco_pz/<Scenario>-<agent_conf>-v0`` (a ``|`` in the partition is written ``_``:
``mamujoco_pz/Humanoid-9_8-v0``) and ``mamujoco_pz/matrix_game-v0``.
"""

from __future__ import annotations

import pettingzoo

NAMESPACE = "mamujoco_pz"

TASKS: tuple[tuple[str, str], ...] = (
    ("Ant", "2x4"),
    ("Ant", "2x4d"),
    ("Ant", "4x2"),
    ("Ant", "8x1"),
    ("HalfCheetah", "2x3"),
    ("HalfCheetah", "3x2"),
    ("HalfCheetah", "6x1"),
    ("Hopper", "3x1"),
    ("Walker2d", "2x3"),
    ("Walker2d", "3x2"),
    ("Walker2d", "6x1"),
    ("Humanoid", "9|8"),
    ("Humanoid", "17x1"),
    ("HumanoidStandup", "9|8"),
    ("HumanoidStandup", "17x1"),
    ("Reacher", "2x1"),
    ("Swimmer", "2x1"),
    ("Pusher", "3p"),
    ("ManyAgentSwimmer", "4x2"),
    ("ManyAgentSwimmer", "10x2"),
    ("ManyAgentAnt", "2x1"),
    ("ManyAgentAnt", "3x1"),
    ("CoupledHalfCheetah", "1p1"),
)
"""Every registered (scenario, agent_conf). ManyAgent* accept any other NxM directly."""


def task_id(scenario: str, agent_conf: str) -> str:
    """The registry id of a task."""
    return f"{NAMESPACE}/{scenario}-{agent_conf.replace('|', '_')}-v0"


MATRIX_GAME_ID = f"{NAMESPACE}/matrix_game-v0"


def register_all() -> list[str]:
    """Register every task (idempotent); returns the ids."""
    registered = set(pettingzoo.parallel_registry)
    ids = []
    for scenario, conf in TASKS:
        tid = task_id(scenario, conf)
        ids.append(tid)
        if tid in registered:
            continue
        kwargs = {"scenario": scenario, "agent_conf": conf}
        pettingzoo.register(
            "parallel", tid, entry_point="mamujoco_pz.mamujoco:MaMuJoCoEnv", kwargs=kwargs
        )
        pettingzoo.register("aec", tid, entry_point="mamujoco_pz.mamujoco_v0:env", kwargs=kwargs)
    if MATRIX_GAME_ID not in registered:
        pettingzoo.register(
            "parallel", MATRIX_GAME_ID, entry_point="mamujoco_pz.matrix_game_v0:parallel_env"
        )
        pettingzoo.register("aec", MATRIX_GAME_ID, entry_point="mamujoco_pz.matrix_game_v0:env")
    ids.append(MATRIX_GAME_ID)
    return ids
