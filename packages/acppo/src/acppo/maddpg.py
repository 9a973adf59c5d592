"""MADDPG (Lowe et al. 2017) for cooperative continuous control, as HARL runs it on MaMuJoCo.

Every agent ``i`` has a deterministic actor ``mu_i(o_i)``; one centralised critic
``Q(s, a_1, ..., a_n)`` on the env state and the joint action serves all agents (the reward is a
team reward). Each iteration the rollout goes into a replay buffer, then
``updates_per_iteration`` gradient steps each sample a mini-batch and do:

- critic: ``mean (Q(s, a) - y)^2`` with ``y = r + gamma (1 - term) Q'(s', mu'(o'))``;
- actors, every ``policy_delay`` critic steps: ``-sum_i mean Q(s, a_1, .., mu_i(o_i), .., a_n)``
  (the other agents' actions from the buffer), all agents in one pass;
- targets by Polyak averaging after each actor step.

Actions are ``mid + half * tanh(.)`` in each agent's box, explored with Gaussian noise in units
of the half-range after a uniform warm-up; a truncated step bootstraps from its final
observation. The reasons for each choice are in docs/algorithms/baselines.md (MADDPG).
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn

from acppo.algorithm import Algorithm, EnvSpec, gradient_step
from acppo.config import TrainConfig, check_positive_floats, check_positive_ints
from acppo.networks import AgentMLP, make_mlp
from acppo.storage import Batch

__all__ = [
    "MADDPG",
    "PRESETS",
    "MADDPGConfig",
    "ReplayBuffer",
    "available_memory_bytes",
    "polyak_update",
    "replay_bytes_per_transition",
]


# --------------------------------------------------------------------------------------------
# configuration


@dataclass
class MADDPGConfig(TrainConfig):
    """A MADDPG run. The field defaults are the ``paper`` preset (see :data:`PRESETS`)."""

    algo: Literal["maddpg"] = "maddpg"
    """The algorithm (MADDPG: deterministic actors, one centralised Q critic, replay buffer)."""
    rollout_length: int = 50
    """Steps per env per iteration, between two rounds of updates (HARL's train_interval 50)."""
    actor_lr: float = 5e-4
    """Actor learning rate (Adam; HARL MADDPG: 5e-4)."""
    critic_lr: float = 1e-3
    """Critic learning rate (Adam; HARL MADDPG: 1e-3)."""
    tau: float = 0.005
    """Polyak coefficient of the target networks, ``target <- tau * net + (1 - tau) * target``,
    in (0, 1] (1: hard copy every actor step)."""
    exploration_noise: float = 0.1
    """Std of the Gaussian exploration noise, in units of each action box's half-range
    ``(high - low) / 2`` (0.1 on a [-1, 1] box is std 0.1); 0 explores only in warm-up."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (one transition: one env step of all agents). It is
    preallocated; a size that does not fit in the available memory is rejected at start."""
    batch_size: int = 1000
    """Transitions per gradient step, sampled uniformly (with replacement) from the buffer."""
    warmup_steps: int = 10_000
    """Env steps (summed over envs) of uniform random actions in the action boxes before the
    actors act and the updates start."""
    updates_per_iteration: int | None = None
    """Gradient steps of the critic per iteration; None: rollout_length (one per vector-env
    step, HARL's update_per_train 1)."""
    policy_delay: int = 1
    """Actor and target updates every this many critic steps (1: MADDPG; 2 is TD3's delay)."""
    shared_actor: bool = False
    """One actor for all agents with a one-hot agent id in its input (True), or one actor per
    agent (False: MADDPG's and HARL's default)."""

    def validate(self) -> MADDPGConfig:
        super().validate()
        check_positive_ints(self, ("buffer_size", "batch_size", "policy_delay"))
        check_positive_floats(self, ("actor_lr", "critic_lr"))
        tau = self.tau
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not 0.0 < tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {tau!r}")
        noise = self.exploration_noise
        if not (isinstance(noise, (int, float)) and math.isfinite(noise) and noise >= 0):
            raise ValueError(f"exploration_noise must be a finite number >= 0, got {noise!r}")
        if isinstance(self.warmup_steps, bool) or not isinstance(self.warmup_steps, int):
            raise ValueError(f"warmup_steps must be an int >= 0, got {self.warmup_steps!r}")
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps must be an int >= 0, got {self.warmup_steps!r}")
        if self.updates_per_iteration is not None:
            check_positive_ints(self, ("updates_per_iteration",))
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"batch_size ({self.batch_size}) must be <= buffer_size ({self.buffer_size})"
            )
        if not isinstance(self.shared_actor, bool):
            raise ValueError(f"shared_actor must be a bool, got {self.shared_actor!r}")
        return self

    @property
    def num_updates(self) -> int:
        """Gradient steps per iteration (``updates_per_iteration`` or ``rollout_length``)."""
        if self.updates_per_iteration is None:
            return self.rollout_length
        return self.updates_per_iteration


PRESETS: dict[str, MADDPGConfig] = {
    # The ACPPO paper (Tables 1-2) gives no MADDPG values. "paper" takes the paper's common ones
    # (hidden 64 x 1, ReLU, gamma 0.99, 4 rollout envs, episodes of 1000 steps: the task
    # default) and standard MADDPG values as HARL runs it on MaMuJoCo otherwise (Adam, actor lr
    # 5e-4, critic lr 1e-3, tau 0.005, noise 0.1, buffer 1e6, batch 1000, 10k warm-up steps,
    # one update per vector-env step every 50 steps, one actor per agent).
    "paper": MADDPGConfig(),
    # Learns on HalfCheetah 2x3 within 100k env steps on 2 cores, where the update is the
    # bottleneck: HARL's MADDPG width, 8 envs, batches of 256, a shorter warm-up, a faster actor
    # (docs/algorithms/baselines.md has the measurements).
    "tuned": MADDPGConfig(
        hidden_sizes=(128, 128),
        actor_lr=1e-3,
        critic_lr=1e-3,
        tau=0.005,
        batch_size=256,
        warmup_steps=5_000,
        num_envs=8,
        rollout_length=50,
    ),
}
"""``paper`` and ``tuned`` presets (``acppo.registry.preset(name, algo="maddpg")``)."""

# --------------------------------------------------------------------------------------------
# building blocks


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """``target <- tau * source + (1 - tau) * target`` for every parameter and floating-point
    buffer (tau = 1 copies)."""
    t_tensors = [*target.parameters(), *(b for b in target.buffers() if b.is_floating_point())]
    s_tensors = [*source.parameters(), *(b for b in source.buffers() if b.is_floating_point())]
    if len(t_tensors) != len(s_tensors):
        raise ValueError("target and source have different parameters")
    for t, s in zip(t_tensors, s_tensors):
        if tau == 1.0:
            t.copy_(s)
        else:
            t.lerp_(s, float(tau))


def replay_bytes_per_transition(spec: EnvSpec) -> int:
    """Bytes of one stored transition: obs and next_obs ``[A, obs_dim]``, states and
    next_states ``[state_dim]``, actions ``[A, act_dim]`` and the reward (float32 each), and
    the terminated flag (1 byte)."""
    a = spec.n_agents
    floats = 2 * a * spec.obs_dim + 2 * spec.state_dim + a * spec.act_dim + 1
    return 4 * floats + 1


def available_memory_bytes() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo``, else free physical pages from ``os.sysconf``,
    else None (unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def check_replay_memory(capacity: int, spec: EnvSpec) -> None:
    """Raise ValueError if a replay buffer of ``capacity`` transitions would not fit in the
    available memory (naming buffer_size, the bytes it needs and what is available)."""
    per = replay_bytes_per_transition(spec)
    need = capacity * per
    available = available_memory_bytes()
    if available is not None and need > available:
        raise ValueError(
            f"buffer_size={capacity} needs {need} bytes ({need / 2**30:.2f} GiB: {per} bytes per "
            f"transition) for the replay buffer, but only {available} bytes "
            f"({available / 2**30:.2f} GiB) of memory are available; use buffer_size <= "
            f"{available // per}"
        )


class ReplayBuffer:
    """A ring buffer of transitions in preallocated tensors (filled from the front, then the
    oldest rows are overwritten)."""

    FIELDS = ("obs", "states", "actions", "rewards", "terminated", "next_obs", "next_states")

    def __init__(
        self, capacity: int, n_agents: int, obs_dim: int, act_dim: int, state_dim: int
    ) -> None:
        self.capacity = int(capacity)
        c, a = self.capacity, n_agents
        # torch.empty: pages are committed as rows are written; unfilled rows are never read.
        self.obs = torch.empty((c, a, obs_dim))
        self.states = torch.empty((c, state_dim))
        self.actions = torch.empty((c, a, act_dim))
        self.rewards = torch.empty((c,))
        self.terminated = torch.empty((c,), dtype=torch.bool)
        self.next_obs = torch.empty((c, a, obs_dim))
        self.next_states = torch.empty((c, state_dim))
        self.ptr = 0
        """Row the next transition goes to."""
        self.size = 0
        """Filled rows."""

    def __len__(self) -> int:
        return self.size

    def add(self, **data: torch.Tensor) -> None:
        """Append ``B`` transitions (keyword per field, leading dim ``B``), in order."""
        if set(data) != set(self.FIELDS):
            raise ValueError(f"add() needs exactly {self.FIELDS}, got {sorted(data)}")
        n = len(data["obs"])
        m = min(n, self.capacity)  # only the last `capacity` rows survive
        start = (self.ptr + n - m) % self.capacity
        idx = (start + torch.arange(m)) % self.capacity
        for name in self.FIELDS:
            getattr(self, name)[idx] = data[name][n - m :].to(getattr(self, name).dtype)
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator | None = None) -> dict:
        """``batch_size`` filled rows drawn uniformly with replacement, by field."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.randint(0, self.size, (batch_size,), generator=generator)
        return {name: getattr(self, name)[idx] for name in self.FIELDS}

    def state(self) -> dict:
        """The filled rows (copies, not views of the whole buffer) and the pointer."""
        rows = {name: getattr(self, name)[: self.size].clone() for name in self.FIELDS}
        return {"capacity": self.capacity, "ptr": self.ptr, "size": self.size, **rows}

    def load_state(self, state: dict) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(
                f"replay buffer of capacity {state['capacity']} cannot be loaded into one of "
                f"capacity {self.capacity}"
            )
        size = int(state["size"])
        for name in self.FIELDS:
            getattr(self, name)[:size] = state[name]
        self.ptr, self.size = int(state["ptr"]), size


def adam(params, lr: float) -> torch.optim.Optimizer:
    """Adam with PyTorch's defaults, in its fused CPU kernel where available (several times
    faster than the per-tensor loop for these small networks; same update rule)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr)


class JointQCritic(nn.Module):
    """``Q(s, a_1..a_n)``: an MLP on the state and the real entries of the joint action.

    ``forward(state [..., state_dim], actions [..., A, act_dim])`` returns ``[...]``.
    """

    def __init__(self, spec: EnvSpec, hidden_sizes, activation: str) -> None:
        super().__init__()
        real = spec.act_mask.reshape(-1).nonzero().squeeze(1)
        self.register_buffer("real_index", real, persistent=False)
        self.net = make_mlp(spec.state_dim + len(real), 1, hidden_sizes, activation)

    def forward(self, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        joint = actions.flatten(-2).index_select(-1, self.real_index)
        return self.net(torch.cat([state, joint], dim=-1)).squeeze(-1)


# --------------------------------------------------------------------------------------------
# the algorithm


class MADDPG(Algorithm):
    """Deterministic actors, one centralised Q critic, their targets and the replay buffer.

    Args:
        cfg: The run's configuration.
        spec: The env's padded sizes, action masks and boxes.
    """

    config_class = MADDPGConfig
    presets = PRESETS
    on_policy = False

    def __init__(self, cfg: MADDPGConfig, spec: EnvSpec) -> None:
        super().__init__(cfg, spec)
        check_replay_memory(cfg.buffer_size, spec)  # before anything is allocated
        self.actor = AgentMLP(
            spec.obs_dim,
            spec.act_dim,
            spec.n_agents,
            "shared" if cfg.shared_actor else "heterogeneous",
            cfg.hidden_sizes,
            cfg.activation,
            last_gain=0.01,  # near-zero initial actions: the middle of the box
        )
        self.critic = JointQCritic(spec, cfg.hidden_sizes, cfg.activation)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = adam(self.actor.parameters(), cfg.actor_lr)
        self.critic_opt = adam(self.critic.parameters(), cfg.critic_lr)
        mask = self.act_mask
        self.register_buffer("act_low", spec.act_low.float() * mask, persistent=False)
        self.register_buffer("act_high", spec.act_high.float() * mask, persistent=False)
        self.register_buffer("act_mid", (self.act_high + self.act_low) / 2, persistent=False)
        self.register_buffer("act_half", (self.act_high - self.act_low) / 2, persistent=False)
        eye = torch.eye(spec.n_agents, dtype=torch.bool).unsqueeze(-1)  # [A, A, 1]
        self.register_buffer("agent_eye", eye, persistent=False)
        # Counters an exact resume needs (saved with the state dict).
        self.register_buffer("env_steps", torch.zeros((), dtype=torch.int64))
        self.register_buffer("critic_steps", torch.zeros((), dtype=torch.int64))
        self.buffer = ReplayBuffer(
            cfg.buffer_size, spec.n_agents, spec.obs_dim, spec.act_dim, spec.state_dim
        )

    # -- acting ---------------------------------------------------------------------------------

    def policy(self, obs: torch.Tensor, actor: nn.Module | None = None) -> torch.Tensor:
        """``mu(o)`` in the action boxes, ``[..., A, act_dim]`` (padding 0)."""
        net = self.actor if actor is None else actor
        return self.act_mid + self.act_half * torch.tanh(net(obs))

    @torch.no_grad()
    def act(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        deterministic: bool = False,
    ) -> tuple[torch.Tensor, None]:
        """Actions ``[N, A, act_dim]``: ``mu(o)`` if deterministic; else uniform in the box
        during warm-up, then ``mu(o)`` plus clipped Gaussian noise. No log-probabilities."""
        if deterministic:
            return self.policy(obs), None
        n = obs.shape[0]
        if int(self.env_steps) < self.cfg.warmup_steps:
            u = torch.rand((n, *self.act_low.shape), generator=generator)
            actions = self.act_low + u * (self.act_high - self.act_low)
        else:
            actions = self.policy(obs)
            if self.cfg.exploration_noise > 0:
                noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype)
                actions = actions + noise * (self.cfg.exploration_noise * self.act_half)
                actions = torch.clamp(actions, self.act_low, self.act_high)
        self.env_steps += n
        return actions * self.act_mask, None

    # -- the update -----------------------------------------------------------------------------

    def critic_loss(self, b: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """TD loss of ``Q(s, a)`` against ``r + gamma (1 - term) Q'(s', mu'(o'))``; and Q."""
        with torch.no_grad():
            next_actions = self.policy(b["next_obs"], self.actor_target)
            next_q = self.critic_target(b["next_states"], next_actions)
            not_done = 1.0 - b["terminated"].float()
            target = b["rewards"] + self.cfg.gamma * not_done * next_q
        q = self.critic(b["states"], b["actions"])
        return (q - target).pow(2).mean(), q.detach()

    def actor_loss(self, b: dict) -> torch.Tensor:
        """``-sum_i mean_B Q(s, a_1, .., mu_i(o_i), .., a_n)``, every agent at once."""
        own = self.policy(b["obs"])  # [B, A, d]
        # joint[b, i, k] = own[b, k] if k == i else the buffer's a_k: agent i's substitution.
        joint = torch.where(self.agent_eye, own.unsqueeze(1), b["actions"].unsqueeze(1))
        states = b["states"].unsqueeze(1).expand(-1, self.n_agents, -1)
        q = self.critic(states, joint)  # [B, A]
        return -q.mean(0).sum()

    def update(self, batch: Batch, order: torch.Tensor, generator: torch.Generator) -> dict:
        """Store the iteration's transitions, then ``num_updates`` gradient steps (none during
        warm-up or while the buffer holds fewer than ``batch_size`` transitions)."""
        del order  # all agents are updated simultaneously
        cfg = self.cfg
        self.buffer.add(
            obs=batch.obs,
            states=batch.states,
            actions=batch.actions,
            rewards=batch.rewards,
            terminated=batch.terminated,
            next_obs=batch.next_obs,
            next_states=batch.next_states,
        )
        qf_losses, q_means, actor_losses = [], [], []
        ready = int(self.env_steps) >= cfg.warmup_steps and len(self.buffer) >= cfg.batch_size
        for _ in range(cfg.num_updates if ready else 0):
            b = self.buffer.sample(cfg.batch_size, generator)
            qf_loss, q = self.critic_loss(b)
            gradient_step(self.critic_opt, self.critic, qf_loss, cfg.max_grad_norm)
            self.critic_steps += 1
            qf_losses.append(qf_loss.detach())
            q_means.append(q.mean())
            if int(self.critic_steps) % cfg.policy_delay == 0:
                self.critic.requires_grad_(False)  # the actor loss only trains the actors
                try:
                    actor_loss = self.actor_loss(b)
                    gradient_step(self.actor_opt, self.actor, actor_loss, cfg.max_grad_norm)
                finally:
                    self.critic.requires_grad_(True)
                actor_losses.append(actor_loss.detach())
                polyak_update(self.actor_target, self.actor, cfg.tau)
                polyak_update(self.critic_target, self.critic, cfg.tau)

        def mean(xs: list[torch.Tensor]) -> float:
            return float(torch.stack(xs).mean()) if xs else math.nan

        return {
            "losses/qf_loss": mean(qf_losses),
            "losses/actor_loss": mean(actor_losses),
            "charts/q_mean": mean(q_means),
            "charts/buffer_size": float(len(self.buffer)),
            "charts/gradient_steps": float(len(qf_losses)),
        }

    # -- checkpoints ----------------------------------------------------------------------------

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_opt, "critic": self.critic_opt}

    def extra_state(self) -> dict:
        return {"replay_buffer": self.buffer.state()}

    def load_extra_state(self, state: dict) -> None:
        self.buffer.load_state(state["replay_buffer"])
