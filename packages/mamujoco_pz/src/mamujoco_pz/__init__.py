"""mamujoco_pz: Multi-Agent MuJoCo and the continuous matrix game as PettingZoo ParallelEnvs.

    from mamujoco_pz import mamujoco_v0, matrix_game_v0
    env = mamujoco_v0.parallel_env("HalfCheetah", "6x1")

or through the PettingZoo registry: ``pettingzoo.make("parallel", "mamujoco_pz/HalfCheetah-6x1-v0")``.
For training, :func:`vector_env` steps many copies on C threads and returns arrays.
"""

from mamujoco_pz import mamujoco_v0, matrix_game_v0
from mamujoco_pz.array_api import ParallelEnvVectorAdapter, VectorMultiAgentEnv, vectorize
from mamujoco_pz.mamujoco import MaMuJoCoEnv, parallel_env
from mamujoco_pz.matrix_game import MatrixGameEnv
from mamujoco_pz.registration import TASKS, register_all, task_id
from mamujoco_pz.robots import SCENARIOS
from mamujoco_pz.vector import MaMuJoCoVectorEnv, vector_env

__version__ = "0.1.0"

REGISTERED_IDS = register_all()

__all__ = [
    "REGISTERED_IDS",
    "SCENARIOS",
    "TASKS",
    "MaMuJoCoEnv",
    "MaMuJoCoVectorEnv",
    "MatrixGameEnv",
    "ParallelEnvVectorAdapter",
    "VectorMultiAgentEnv",
    "mamujoco_v0",
    "matrix_game_v0",
    "parallel_env",
    "task_id",
    "vector_env",
    "vectorize",
]
