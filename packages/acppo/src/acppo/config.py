"""Typed configuration of a training run: the fields every algorithm shares, the on-policy
family's, and ACPPO's, with the paper's and a tuned preset.

Every field has a docstring (the CLI of ``examples/train_acppo.py`` is generated from them by
tyro). ``validate`` rejects bad values before any work starts, naming the field and what is
allowed. The baselines' configs subclass :class:`PPOConfig` or :class:`TrainConfig` in their own
modules; :func:`preset` finds any algorithm's presets through :mod:`acppo.registry`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar, Literal

Algo = Literal["acppo-ps", "acppo-d", "acppo-ha"]
"""ACPPO-PS: shared weights, soft threshold (eq. 20). ACPPO-D: shared weights, hard threshold
(eq. 15). ACPPO-HA: one network per agent, soft threshold."""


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


@dataclass
class TrainConfig:
    """What every algorithm's run has: task, budget, networks, outputs."""

    ALGOS: ClassVar[tuple[str, ...]] = ()
    """The ``algo`` values this config class serves (set by each subclass)."""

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
    """Threads stepping the physics (mamujoco_pz tasks)."""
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

    def validate(self) -> TrainConfig:
        """Raise ValueError naming the first bad field and what is allowed; returns self."""
        from acppo.registry import ALGORITHMS

        if self.algo not in ALGORITHMS:
            raise ValueError(f"unknown algo {self.algo!r}; available: {sorted(ALGORITHMS)}")
        if self.ALGOS and self.algo not in self.ALGOS:
            raise ValueError(
                f"algo {self.algo!r} is not configured by {type(self).__name__} "
                f"(it serves {list(self.ALGOS)}); use acppo.config.preset(..., algo={self.algo!r})"
            )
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
class PPOConfig(TrainConfig):
    """The on-policy family (ACPPO, IPPO, MAPPO, HAPPO, HATRPO): Gaussian actors, GAE."""

    gae_lambda: float = 0.95
    """GAE lambda."""
    actor_lr: float = 5e-6
    """Actor learning rate (paper Table 2)."""
    critic_lr: float = 5e-3
    """Critic learning rate (paper Table 1)."""
    optimizer: Literal["rmsprop", "adam"] = "adam"
    """RMSprop (ACPPO, paper §5) or Adam (the baselines)."""
    ppo_epochs: int = 5
    """Policy epochs per iteration (paper Table 2: 50 for ACPPO, 5 for the PPO baselines)."""
    critic_epochs: int = 5
    """Critic epochs per iteration."""
    num_minibatches: int = 1
    """Mini-batches per epoch (paper: 1)."""
    clip_eps: float = 0.2
    """PPO clip range."""
    entropy_coef: float = 0.01
    """Entropy bonus."""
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

    def validate(self) -> PPOConfig:
        super().validate()
        check_positive_ints(self, ("ppo_epochs", "critic_epochs", "num_minibatches"))
        check_positive_floats(
            self, ("actor_lr", "critic_lr", "clip_eps", "std_x_coef", "std_y_coef")
        )
        check_unit_interval(self, ("gae_lambda",))
        if self.entropy_coef < 0:
            raise ValueError(f"entropy_coef must be >= 0, got {self.entropy_coef!r}")
        batch = self.num_envs * self.rollout_length
        if self.num_minibatches > batch:
            raise ValueError(f"num_minibatches must be <= the batch size {batch}")
        return self


@dataclass
class ACPPOConfig(PPOConfig):
    """An ACPPO run (ACPPO-PS, ACPPO-D or ACPPO-HA)."""

    ALGOS: ClassVar[tuple[str, ...]] = ("acppo-ps", "acppo-d", "acppo-ha")

    algo: Algo = "acppo-ps"
    """acppo-ps (shared weights, soft threshold), acppo-d (shared, hard) or acppo-ha (per agent)."""
    optimizer: Literal["rmsprop", "adam"] = "rmsprop"
    """RMSprop for ACPPO (paper §5), Adam otherwise."""
    ppo_epochs: int = 50
    """Policy epochs per iteration (paper Table 2: 50 for ACPPO)."""
    critic_epochs: int = 5
    """Epochs of the critic and of the advantage network per iteration."""
    alpha_eps: float = 0.2
    """Clip range of the soft coefficient, ``clip(exp(.), 1 - eps, 1 + eps)`` (eq. 20)."""
    advantage_source: Literal["gae", "network"] = "gae"
    """Which advantage enters eq. 21: the GAE estimate (default) or the advantage network."""

    def validate(self) -> ACPPOConfig:
        super().validate()
        if not 0.0 < self.alpha_eps < 1.0:
            raise ValueError(f"alpha_eps must be in (0, 1), got {self.alpha_eps!r}")
        return self

    @property
    def shared(self) -> bool:
        """Whether the agents share weights (ACPPO-PS and -D)."""
        return self.algo != "acppo-ha"

    @property
    def threshold(self) -> Literal["soft", "hard"]:
        """The coefficient rule: hard for ACPPO-D (eq. 15), soft otherwise (eq. 20)."""
        return "hard" if self.algo == "acppo-d" else "soft"


PRESETS: dict[str, ACPPOConfig] = {
    # Tables 1-2 of the paper exactly.
    "paper": ACPPOConfig(),
    # Learns within a few million steps on 2 cores: the paper's actor lr (5e-6) comes from an
    # early HAPPO script whose authors later used 5e-4; fewer policy epochs keep updates short.
    "tuned": ACPPOConfig(
        actor_lr=5e-4,
        critic_lr=5e-3,
        ppo_epochs=10,
        critic_epochs=5,
        num_minibatches=4,
        num_envs=8,
        rollout_length=250,
        activation="tanh",
    ),
}


TASK_DEFAULTS: dict[str, dict[str, object]] = {
    # The matrix game (one-step bandit, reward only on the strip |x - y| < 0.01, x, y > 0).
    # Each agent's advantage is the team's, and whether a sample lands on the strip depends on
    # the partner's noise as much as on the agent's own action: at greedy means of 0.8 and std
    # 0.02 the exact gradient of one agent's mean is about +0.1, its estimate from a batch of
    # 500 has a std of about 1.4. Several PPO epochs on such a batch fit its noise (measured
    # with RMSprop, 5 epochs, clip 0.5: the means stall on the strip at 0.7-0.9, greedy
    # 1.5-1.8, and only 1-3 seeds of 5 reach the corner at 200k). One epoch per batch with
    # Adam averages the gradient over the last ~10 batches (its momentum, beta1 0.9) and climbs
    # straight to the corner: measured greedy 2.80 on seeds 1-5 for ACPPO-PS and seeds 1-10 for
    # ACPPO-D (actor lr 1e-3: ACPPO-D 4 of 5). With one epoch the PPO ratio is 1 throughout,
    # so the clip range does not act. Also: many short batches (50 envs x 10 steps: one-step
    # episodes, so the rollout length is free; 400 iterations in 200k), a small std from the
    # start (std_y_coef 0.04: std 0.03, at most 0.04, so ~20% of samples hit the strip) and no
    # entropy bonus (it only holds the std up). docs/results.md (experiment 1) has the figures
    # and the variants that did not work.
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
"""Per-task defaults of the ``tuned`` preset, keyed by ``env``; explicit overrides win. The
``paper`` preset stays exactly Tables 1-2 and ignores this table."""


def preset(name: str, **overrides: object) -> TrainConfig:
    """A copy of preset ``name`` ("paper" or "tuned") of ``overrides["algo"]`` (default
    ``acppo-ps``), with fields overridden.

    For ``tuned``, the algorithm's per-task defaults (for ACPPO :data:`TASK_DEFAULTS`) for the
    requested ``env`` (the override, else the preset's) are applied first, then ``overrides``.
    """
    from acppo.registry import algorithm

    spec = algorithm(str(overrides.get("algo", "acppo-ps")))
    presets = spec.presets()
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; available: {sorted(presets)}")
    base = dataclasses.replace(presets[name], algo=spec.name)
    if name == "tuned":
        env = overrides.get("env", base.env)
        overrides = {**spec.task_defaults().get(str(env), {}), **overrides}
    return dataclasses.replace(base, **overrides)


__all__ = [
    "PRESETS",
    "TASK_DEFAULTS",
    "ACPPOConfig",
    "Algo",
    "PPOConfig",
    "TrainConfig",
    "preset",
]
