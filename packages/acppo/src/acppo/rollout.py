"""Collection: a vector env, the model acting in it and where the env is.

:class:`Rollout` is the one collector of the package: the trainer, the Ray rollout workers and
the benchmarks all call :meth:`Rollout.collect`. Its state (env state, action-noise generator,
last observations) is what a checkpoint or a replacement worker needs to continue exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from acppo import envs
from acppo.algorithm import Algorithm, EnvSpec
from acppo.gae import compute_gae
from acppo.networks import frozen_weights
from acppo.storage import Batch, RolloutBuffer, is_aligned

__all__ = ["Rollout", "padded_observations"]


def padded_observations(env: Any, obs: dict[str, np.ndarray]) -> torch.Tensor:
    """The env's per-agent observations as one ``[N, A, obs_dim]`` float32 tensor."""
    return torch.as_tensor(env.pad_observations(obs), dtype=torch.float32)


class Rollout:
    """Collects ``rollout_length`` steps of every copy of ``env`` with ``model``.

    Args:
        cfg: the run's config (``rollout_length``, ``num_envs``, ``gamma``, ``gae_lambda``).
        env: a vector env (``mamujoco_pz.VectorMultiAgentEnv``).
        model: the algorithm acting (its weights are frozen during a collect).
        spec: ``EnvSpec.from_env(env)``.
        generator: the action noise (shared with the update's mini-batch shuffles in the
            trainer's own rollout).
    """

    def __init__(
        self,
        cfg: Any,
        env: Any,
        model: Algorithm,
        spec: EnvSpec,
        generator: torch.Generator,
    ) -> None:
        self.cfg, self.env, self.model, self.spec = cfg, env, model, spec
        self.generator = generator
        self.obs: torch.Tensor | None = None
        """Last padded observations ``[N, A, obs_dim]`` (None before :meth:`reset`)."""
        self.state: torch.Tensor | None = None
        """Last env states ``[N, state_dim]``."""

    def reset(self, seed: int) -> None:
        """Reset the env (copy ``i`` gets ``seed + i``)."""
        obs, _ = self.env.reset(seed=seed)
        self.obs, self.state = self._padded(obs), self._env_state()

    @property
    def started(self) -> bool:
        return self.obs is not None

    def _padded(self, obs: dict[str, np.ndarray]) -> torch.Tensor:
        return padded_observations(self.env, obs)

    def _env_state(self) -> torch.Tensor:
        return torch.as_tensor(self.env.state(), dtype=torch.float32)

    # -- state ----------------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """``env`` (None where the env cannot save it, with ``env_unsaved`` saying why),
        ``generator``, ``obs`` and ``state``: enough to continue bit-identically."""
        env, unsaved = envs.env_state(self.env)
        return {
            "env": env,
            "env_unsaved": unsaved,
            "generator": self.generator.get_state(),
            "obs": None if self.obs is None else self.obs.clone(),
            "state": None if self.state is None else self.state.clone(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`get_state` whose ``env`` was saved."""
        self.generator.set_state(state["generator"])
        if state["env"] is not None:
            self.env.set_state(state["env"])
        self.obs, self.state = state["obs"], state["state"]

    # -- collection -----------------------------------------------------------------------------

    def collect(self) -> tuple[Batch, list[float]]:
        """One rollout of ``rollout_length`` steps from every env and the returns of the
        episodes that ended in it; for on-policy algorithms also the values and GAE
        (time-limit aware: a truncated episode bootstraps from the value of its final
        observation). The weights are frozen meanwhile (``frozen_weights``)."""
        if self.obs is None:
            raise RuntimeError("Rollout.collect() before reset()")
        with frozen_weights():
            return self._collect()

    def _collect(self) -> tuple[Batch, list[float]]:
        cfg, env, model, spec = self.cfg, self.env, self.model, self.spec
        on_policy = model.on_policy
        t_len = cfg.rollout_length
        buf = RolloutBuffer(
            t_len, cfg.num_envs, spec.n_agents, spec.obs_dim, spec.act_dim, spec.state_dim
        )
        finished: list[float] = []
        # Each observation and state is written once, as float32, into its step of the buffer
        # (numpy views: a numpy assignment costs ~1 us, a tensor conversion and indexed copy
        # ~15 us; float64 -> float32 rounds the same); the policy reads that step in place.
        obs_np, states_np = buf.obs.numpy(), buf.states.numpy()
        actions_np, log_probs_np = buf.actions.numpy(), buf.log_probs.numpy()
        values_np, final_values_np = buf.values.numpy(), buf.final_values.numpy()
        rewards_np, terminated_np = buf.rewards.numpy(), buf.terminated.numpy()
        truncated_np = buf.truncated.numpy()
        pad = _Padder(env, spec)
        low, high = (b.numpy().astype(np.float64) for b in (spec.act_low, spec.act_high))
        ended: list[tuple[int, np.ndarray, torch.Tensor, torch.Tensor]] = []
        obs_np[0], states_np[0] = self.obs.numpy(), self.state.numpy()
        # The states enter the networks as the env gives them (a gather may be column-major,
        # and a matmul rounds by the input's layout); only the observations are read in place.
        state = self.state
        with torch.inference_mode():
            obs = _step_input(buf.obs, 0)
            for t in range(t_len):
                actions, logp = model.act(obs, state, self.generator)
                actions_np[t] = actions.numpy()
                if on_policy:
                    log_probs_np[t] = logp.numpy()
                    values_np[t] = model.value(obs, state).numpy()
                # np.clip's values, bit for bit (signed zeros and NaN included), 4x faster
                clipped = np.minimum(np.maximum(actions.numpy(), low), high)  # float64
                next_obs, rewards, terminated, truncated, infos = env.step(clipped)
                rewards_np[t], terminated_np[t], truncated_np[t] = rewards, terminated, truncated
                pad(next_obs, obs_np[t + 1])
                obs, state = _step_input(buf.obs, t + 1), self._env_state()
                states_np[t + 1] = state.numpy()
                if "_final_obs" in infos:
                    done = infos["_final_obs"]
                    final = padded_observations(env, infos["final_obs"])
                    final_state = torch.as_tensor(infos["final_state"], dtype=torch.float32)
                    ended.append((t, done, final, final_state))
                    if on_policy:
                        final_values_np[t] = model.value(final, final_state).numpy()
                    finished.extend(float(r) for r in infos["episode_return"][done])
        # The observations after each step: the next step's, the final ones where an episode
        # ended (the next step's are the next episode's first).
        buf.next_obs.copy_(buf.obs[1:])
        buf.next_states.copy_(buf.states[1:])
        for t, done, final, final_state in ended:
            rows = torch.as_tensor(done)
            buf.next_obs[t][rows] = final[rows]
            buf.next_states[t][rows] = final_state[rows]
        self.obs, self.state = buf.obs[t_len].clone(), state.clone()
        advantages = returns = None
        if on_policy:
            advantages, returns = compute_gae(
                buf.rewards,
                buf.values,
                buf.terminated,
                buf.truncated,
                model.value(self.obs, self.state),
                cfg.gamma,
                cfg.gae_lambda,
                final_values=buf.final_values,
            )
        return buf.flatten(advantages, returns, on_policy), finished


def _step_input(steps: torch.Tensor, t: int) -> torch.Tensor:
    """Step ``t`` of a buffer as a network input: in place where it starts as a fresh tensor
    would (:func:`acppo.storage.is_aligned`), else a fresh copy (same values either way)."""
    x = steps[t]
    return x if is_aligned(x) else x.clone()


class _Padder:
    """Writes an env's per-agent observations into a float32 ``[N, A, obs_dim]`` array as
    ``env.pad_observations`` lays them out (zero past ``obs_mask``), without the float64
    intermediate; envs without ``obs_mask`` go through ``pad_observations``."""

    def __init__(self, env: Any, spec: EnvSpec) -> None:
        self.env = env
        mask = getattr(env, "obs_mask", None)
        self.agents = list(env.possible_agents)
        self.index = None if mask is None else np.flatnonzero(np.asarray(mask).reshape(-1))

    def __call__(self, obs: dict[str, np.ndarray], out: np.ndarray) -> None:
        if self.index is None:
            out[...] = self.env.pad_observations(obs)
            return
        flat = np.concatenate([obs[a] for a in self.agents], axis=1)
        out.reshape(len(out), -1)[:, self.index] = flat
