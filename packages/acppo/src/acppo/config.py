"""Typed configuration of a training run: the fields every algorithm shares and the on-policy
family's, with the values the family's presets share.

Every field has a docstring (the CLI of ``examples/train_acppo.py`` is generated from them by
tyro). ``validate`` rejects bad values before any work starts, naming the field and what is
allowed. Each algorithm's config subclasses one of these in the algorithm's own module and
names the algorithm once, as the ``Literal`` of its ``algo`` field.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import dataclass
from typing import Literal


def check_positive_ints(cfg: object, names: tuple[str, ...]) -> None:
    """Raise ValueError naming the first of ``names`` that is not an int >= 1."""
    for name in names:
        value = getattr(cfg, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")


def check_positive_floats(cfg: object, names: tuple[str, ...]) -> None:
    """Raise ValueError naming the first of ``names`` that is not a finite number > 0."""
    for name in names:
        value = getattr(cfg, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def check_unit_interval(cfg: object, names: tuple[str, ...]) -> None:
    """Raise ValueError naming the first of ``names`` outside [0, 1]."""
    for name in names:
        value = getattr(cfg, name)
        if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
            raise ValueError(f"{name} must be in [0, 1], got {value!r}")


def _choices(hint: object) -> tuple[object, ...] | None:
    """The values a ``bool`` or ``Literal`` hint allows, unions of those and ``None``
    included, or None where the hint admits values beyond a fixed set (``str``, ``int``, ...)."""
    if hint is bool:
        return (False, True)
    if typing.get_origin(hint) is Literal:
        return typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        allowed: list[object] = []
        for member in typing.get_args(hint):
            if member is type(None):
                allowed.append(None)
            elif (choices := _choices(member)) is not None:
                allowed += choices
            else:
                return None
        return tuple(allowed)
    return None


def check_choices(cfg: object) -> None:
    """Raise ValueError naming the first field whose value is not one of the choices its
    ``bool`` or ``Literal`` hint allows (``algo`` excepted: its own check names the config class
    to use)."""
    hints = typing.get_type_hints(type(cfg))
    for field in dataclasses.fields(cfg):  # type: ignore[arg-type]
        allowed = None if field.name == "algo" else _choices(hints[field.name])
        value = getattr(cfg, field.name)
        # type() as well as ==: 1 == True and 0 == False must not pass for a bool choice.
        if allowed is not None and not any(type(value) is type(a) and value == a for a in allowed):
            raise ValueError(
                f"{field.name} must be one of {', '.join(map(repr, allowed))}; got {value!r}"
            )


@dataclass
class TrainConfig:
    """What every algorithm's run has: task, budget, networks, outputs."""

    # -- task ---------------------------------------------------------------------------------
    env: str = "HalfCheetah"
    """A mamujoco_pz scenario (HalfCheetah, Ant, ManyAgentSwimmer, ...), ``matrix_game``, or
    any PettingZoo ParallelEnv whose spaces are 1-D Boxes, as ``module:callable`` (a factory
    that builds a new env when called without arguments, e.g.
    ``mamujoco_pz.matrix_game_v0:parallel_env``). Entry points run on the generic vector
    adapter; ``agent_conf``, ``agent_obsk``, ``max_cycles`` and ``num_threads`` do not apply
    to them (configure the env in its factory)."""
    agent_conf: str | None = "6x1"
    """Partition of the robot among agents (e.g. ``6x1``); ignored by the matrix game and
    entry points."""
    agent_obsk: int | None = 1
    """Observation depth in the joint graph (None: every agent observes the full state)."""
    max_cycles: int | None = None
    """Episode length; None: the task's default (1000 for most robots)."""

    # -- run ----------------------------------------------------------------------------------
    algo: str = "acppo-ps"
    """The algorithm (see ``acppo.registry.ALGORITHMS``)."""
    seed: int = 1
    """Seed of the networks, the action noise and the envs (copy i of the envs gets seed + i)."""
    total_steps: int = 2_000_000
    """Env steps of one copy summed over copies (the paper's x axis)."""
    num_envs: int = 4
    """Rollout envs (paper: 4 rollout threads)."""
    num_threads: int = 2
    """Threads stepping the physics (mamujoco_pz tasks): the cores the run owns. With 2 or more
    and one torch thread, PPO-family updates run the critic beside the policy on a second thread
    (``acppo.overlap``; the same results to the bit)."""
    torch_threads: int = 1
    """PyTorch intra-op threads. The networks are tiny: one thread is an order of magnitude
    faster than two on a 2-core machine that also steps the physics."""
    update_threads: int | None = None
    """PyTorch intra-op threads during the update (None: ``torch_threads``). The physics is
    idle then, so on an otherwise idle machine one thread per core speeds up large updates
    (measured 1.4x with the paper's batch of 4 x 1000 on 2 cores). Where other runs share the
    cores keep 1: contended threads can make an update several times slower. The thread count
    can change float rounding, so runs with different values differ slightly."""
    rollout_length: int = 1000
    """Steps per env per iteration (paper: episode length 1000; batch = num_envs x this)."""
    gamma: float = 0.99
    """Discount."""
    max_grad_norm: float = 10.0
    """Gradient clipping (paper: 10)."""
    hidden_sizes: tuple[int, ...] = (64,)
    """Hidden layers of every network (paper: one layer of 64)."""
    activation: Literal["relu", "tanh"] = "relu"
    """Activation (paper: ReLU)."""

    workers: int = 1
    """Rollout workers. 1: the trainer's process collects (no Ray needed). N > 1: N Ray actors
    each hold a vector env of ``num_envs`` copies and collect with the current weights every
    iteration; the batch is N x num_envs x rollout_length (needs the ``ray`` extra)."""
    ray_address: str | None = None
    """Ray cluster to join with ``workers > 1`` (e.g. ``auto`` or ``host:6379``); None starts a
    local Ray instance."""
    worker_timeout_s: float | None = 600.0
    """Seconds the learner waits for a worker's batch (``workers > 1``) before it treats the
    worker as hung: the worker is killed and replaced, as a dead one is, and the run's result is
    unchanged. None waits indefinitely. The default is far above any iteration of the shipped
    tasks (a few seconds) and still ends a silent stall of a cluster run."""

    # -- outputs ------------------------------------------------------------------------------
    run_dir: str | None = None
    """Output directory; None: ``runs/<env>__<algo>__<seed>__<time>``."""
    checkpoint_every: int = 10
    """Write a checkpoint every this many iterations (atomically; the last one is kept)."""
    eval_episodes: int = 32
    """Deterministic evaluation episodes at the end (paper: 32)."""
    video: bool = False
    """Record one deterministic episode to ``video.mp4`` at the end (needs MuJoCo rendering,
    e.g. ``MUJOCO_GL=egl``, and imageio; skipped with a message where unavailable)."""
    progress: bool = True
    """Show a progress bar."""

    @classmethod
    @functools.cache
    def algos(cls) -> tuple[str, ...]:
        """The ``algo`` values this config class serves: the ``Literal`` of its ``algo`` field
        (empty for the shared base classes, whose ``algo`` is any string)."""
        return tuple(typing.get_args(typing.get_type_hints(cls)["algo"]))

    def validate(self) -> TrainConfig:
        """Raise ValueError naming the first bad field and what is allowed; returns self."""
        served = self.algos()
        if served and self.algo not in served:
            raise ValueError(
                f"algo {self.algo!r} is not configured by {type(self).__name__} "
                f"(it serves {list(served)}); use acppo.registry.preset(..., algo={self.algo!r})"
            )
        check_choices(self)
        check_positive_ints(
            self,
            (
                "total_steps",
                "num_envs",
                "num_threads",
                "torch_threads",
                "rollout_length",
                "checkpoint_every",
                "workers",
            ),
        )
        if self.update_threads is not None:
            check_positive_ints(self, ("update_threads",))
        if self.eval_episodes < 0:
            raise ValueError(f"eval_episodes must be >= 0, got {self.eval_episodes!r}")
        check_positive_floats(self, ("max_grad_norm",))
        if self.worker_timeout_s is not None:
            check_positive_floats(self, ("worker_timeout_s",))
        check_unit_interval(self, ("gamma",))
        if not self.hidden_sizes or any(h < 1 for h in self.hidden_sizes):
            raise ValueError(f"hidden_sizes must be positive ints, got {self.hidden_sizes!r}")
        batch = self.workers * self.num_envs * self.rollout_length
        if self.total_steps < batch:
            raise ValueError(
                f"total_steps ({self.total_steps}) is smaller than one batch "
                f"(workers x num_envs x rollout_length = {batch})"
            )
        return self


@dataclass
class OnPolicyConfig(TrainConfig):
    """The on-policy family (ACPPO, IPPO, MAPPO, HAPPO, HATRPO): Gaussian actors, a critic
    trained on the team return, GAE."""

    gae_lambda: float = 0.95
    """GAE lambda."""
    critic_lr: float = 5e-3
    """Critic learning rate (paper Table 1)."""
    optimizer: Literal["rmsprop", "adam"] = "adam"
    """RMSprop (ACPPO, paper §5) or Adam (the baselines)."""
    critic_epochs: int = 5
    """Critic epochs per iteration."""
    num_minibatches: int = 1
    """Mini-batches per epoch (paper: 1)."""
    clip_eps: float = 0.2
    """PPO clip range of the policy ratio, and the range of value clipping."""
    std_x_coef: float = 1.0
    """Std parameterisation ``sigmoid(log_std / std_x_coef) * std_y_coef`` (paper: 1)."""
    std_y_coef: float = 0.5
    """See std_x_coef (paper: 0.5)."""
    agent_order: Literal["random", "fixed"] = "random"
    """Order in which the agents are visited in an update (ACPPO's policy subsets, HAPPO's and
    HATRPO's sequential updates): a fresh permutation per iteration, or 0..n-1."""
    normalize_advantages: bool = True
    """Standardise the advantages of a batch before the policy loss."""
    value_normalization: bool = True
    """Normalise the critic's targets with running statistics."""
    value_loss: Literal["huber", "mse", "squared"] = "huber"
    """Critic loss: Huber (MAPPO), ``mse`` (HARL's ``0.5 * error^2``) or ``squared``
    (``error^2``, the paper's eq. 22)."""
    huber_delta: float = 10.0
    """Huber loss threshold (MAPPO: 10)."""
    value_clip: bool = True
    """Clip the new value predictions to ``old +- clip_eps`` (MAPPO's value clipping)."""

    def validate(self) -> OnPolicyConfig:
        super().validate()
        check_positive_ints(self, ("critic_epochs", "num_minibatches"))
        check_positive_floats(
            self, ("critic_lr", "clip_eps", "std_x_coef", "std_y_coef", "huber_delta")
        )
        check_unit_interval(self, ("gae_lambda",))
        batch = self.num_envs * self.rollout_length
        if self.num_minibatches > batch:
            raise ValueError(f"num_minibatches must be <= the batch size {batch}")
        return self


@dataclass
class PPOConfig(OnPolicyConfig):
    """On-policy algorithms whose actors take PPO's clipped steps (all but HATRPO)."""

    actor_lr: float = 5e-6
    """Actor learning rate (paper Table 2)."""
    ppo_epochs: int = 5
    """Policy epochs per iteration (paper Table 2: 50 for ACPPO, 5 for the PPO baselines)."""
    entropy_coef: float = 0.01
    """Entropy bonus."""

    def validate(self) -> PPOConfig:
        super().validate()
        check_positive_ints(self, ("ppo_epochs",))
        check_positive_floats(self, ("actor_lr",))
        if self.entropy_coef < 0:
            raise ValueError(f"entropy_coef must be >= 0, got {self.entropy_coef!r}")
        return self


TUNED_FIELDS: dict[str, object] = dict(
    actor_lr=5e-4,
    critic_lr=5e-3,
    ppo_epochs=10,
    num_minibatches=4,
    num_envs=8,
    rollout_length=250,
    activation="tanh",
)
"""What every on-policy ``tuned`` preset sets over the paper's values (Tables 1-2), so that a
comparison under it differs only in the algorithm; docs/algorithms/baselines.md says why each."""

TASK_DEFAULTS: dict[str, dict[str, object]] = {
    # One-step bandit with a narrow rewarding strip: one Adam epoch per batch of many short
    # rollouts and a small std (docs/results.md, experiment 1, has the measurements).
    "matrix_game": {
        "optimizer": "adam",
        "num_envs": 50,
        "rollout_length": 10,
        "ppo_epochs": 1,
        "num_minibatches": 1,
        "actor_lr": 2e-3,
        "std_y_coef": 0.04,
        "entropy_coef": 0.0,
    },
}
"""Per-task defaults of every on-policy ``tuned`` preset, keyed by ``env``; explicit overrides
win. The ``paper`` presets stay exactly Tables 1-2 and ignore this table."""


__all__ = [
    "TASK_DEFAULTS",
    "TUNED_FIELDS",
    "OnPolicyConfig",
    "PPOConfig",
    "TrainConfig",
    "check_positive_floats",
    "check_positive_ints",
    "check_unit_interval",
]
