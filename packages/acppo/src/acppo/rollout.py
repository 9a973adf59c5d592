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
from acppo.storage import Batch, RolloutBuffer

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
        buf = RolloutBuffer(
            cfg.rollout_length,
            cfg.num_envs,
            spec.n_agents,
            spec.obs_dim,
            spec.act_dim,
            spec.state_dim,
        )
        finished: list[float] = []
        obs, state = self.obs, self.state
        # numpy views of the env-side buffers: a numpy assignment costs ~1 us, a tensor
        # conversion and indexed copy ~15 us, per step (float64 -> float32 rounds the same).
        rewards_np, terminated_np = buf.rewards.numpy(), buf.terminated.numpy()
        truncated_np = buf.truncated.numpy()
        for t in range(cfg.rollout_length):
            actions, logp = model.act(obs, state, self.generator)
            buf.obs[t], buf.states[t], buf.actions[t] = obs, state, actions
            if on_policy:
                buf.log_probs[t] = logp
                buf.values[t] = model.value(obs, state)
            clipped = spec.clip(actions.numpy().astype(np.float64))
            next_obs, rewards, terminated, truncated, infos = env.step(clipped)
            rewards_np[t], terminated_np[t], truncated_np[t] = rewards, terminated, truncated
            obs, state = self._padded(next_obs), self._env_state()
            buf.next_obs[t], buf.next_states[t] = obs, state
            if "_final_obs" in infos:
                done = torch.as_tensor(infos["_final_obs"])
                final = self._padded(infos["final_obs"])
                final_state = torch.as_tensor(infos["final_state"], dtype=torch.float32)
                buf.next_obs[t][done] = final[done]
                buf.next_states[t][done] = final_state[done]
                if on_policy:
                    buf.final_values[t] = model.value(final, final_state)
                finished.extend(float(r) for r in infos["episode_return"][infos["_final_obs"]])
        self.obs, self.state = obs, state
        advantages = returns = None
        if on_policy:
            advantages, returns = compute_gae(
                buf.rewards,
                buf.values,
                buf.terminated,
                buf.truncated,
                model.value(obs, state),
                cfg.gamma,
                cfg.gae_lambda,
                final_values=buf.final_values,
            )
        return buf.flatten(advantages, returns, on_policy), finished
