"""mamujoco_pz: Multi-Agent MuJoCo and the continuous matrix game as PettingZoo ParallelEnvs."""

from mamujoco_pz.mamujoco import MaMuJoCoEnv, parallel_env
from mamujoco_pz.robots import SCENARIOS

__version__ = "0.1.0"

__all__ = ["SCENARIOS", "MaMuJoCoEnv", "parallel_env"]
