"""The ACPPO training loop: collect a batch from a vector env, update, log, checkpoint.

Outputs go to the run directory: ``config.json``, ``metrics.csv`` (one row per iteration,
CleanRL-style names ``charts/...`` and ``losses/...``), TensorBoard events when tensorboard is
installed, ``checkpoint.pt`` (written atomically every ``checkpoint_every`` iterations) and,
at the end, ``learning_curve.png`` and ``eval.json``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acppo.acppo import ACPPO, Batch
from acppo.config import ACPPOConfig
from acppo.gae import compute_gae

TIMING_KEYS = ("charts/SPS", "time/elapsed")
"""Metrics that depend on wall time (everything else is reproducible for a fixed seed)."""


def make_env(cfg: ACPPOConfig, num_envs: int | None = None, seed_offset: int = 0):
    """The vector env of the task: the fast path for mamujoco_pz, the adapter otherwise."""
    import mamujoco_pz
    from mamujoco_pz import matrix_game_v0

    n = cfg.num_envs if num_envs is None else num_envs
    if cfg.env == "matrix_game":
        return mamujoco_pz.vectorize(matrix_game_v0.parallel_env, n)
    return mamujoco_pz.vector_env(
        cfg.env,
        cfg.agent_conf,
        cfg.agent_obsk,
        num_envs=n,
        num_threads=cfg.num_threads,
        max_cycles=cfg.max_cycles,
    )


class _Bounds:
    """Padded per-agent action bounds, to clip sampled actions into the action boxes."""

    def __init__(self, env) -> None:
        n, d = len(env.possible_agents), max(env.act_dims)
        self.low, self.high = np.zeros((n, d)), np.zeros((n, d))
        for i, agent in enumerate(env.possible_agents):
            space = env.action_space(agent)
            self.low[i, : space.shape[0]] = space.low
            self.high[i, : space.shape[0]] = space.high

    def clip(self, actions: np.ndarray) -> np.ndarray:
        return np.clip(actions, self.low, self.high)


def default_run_dir(cfg: ACPPOConfig) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    conf = "" if cfg.env == "matrix_game" else f"-{cfg.agent_conf}".replace("|", "_")
    return Path("runs") / f"{cfg.env}{conf}__{cfg.algo}__{cfg.seed}__{stamp}"


class Trainer:
    """One ACPPO run. ``Trainer(cfg).train()``, or ``Trainer.resume(run_dir).train()``."""

    def __init__(self, cfg: ACPPOConfig, run_dir: str | os.PathLike | None = None) -> None:
        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir or cfg.run_dir or default_run_dir(cfg))
        self.env = make_env(cfg)
        env = self.env
        self.n_agents = len(env.possible_agents)
        self.obs_dim, self.act_dim = max(env.obs_dims), max(env.act_dims)
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        self.model = ACPPO(
            cfg, self.n_agents, self.obs_dim, self.act_dim, torch.as_tensor(env.act_mask)
        )
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.order_rng = np.random.default_rng(cfg.seed)
        self.bounds = _Bounds(env)
        self.iteration = 0
        self.global_step = 0
        self.batch_size = cfg.num_envs * cfg.rollout_length
        self.num_iterations = cfg.total_steps // self.batch_size
        self._obs = None
        self._recent_returns: list[float] = []

    # -- checkpoints ----------------------------------------------------------------------------

    def checkpoint(self) -> None:
        """Write ``checkpoint.pt`` atomically (a temp file, then an ``os.replace``)."""
        state = {
            "iteration": self.iteration,
            "global_step": self.global_step,
            "model": self.model.state_dict(),
            "optimizers": self.model.optimizer_state(),
            "generator": self.generator.get_state(),
            "order_rng": self.order_rng.bit_generator.state,
            "obs": self._obs,
            "recent_returns": self._recent_returns,
            "env": self.env.get_state() if hasattr(self.env, "get_state") else None,
        }
        tmp = self.run_dir / "checkpoint.pt.tmp"
        torch.save(state, tmp)
        os.replace(tmp, self.run_dir / "checkpoint.pt")

    @classmethod
    def resume(cls, run_dir: str | os.PathLike) -> Trainer:
        """Continue a run from its last checkpoint; metrics rows after it are dropped."""
        run_dir = Path(run_dir)
        config_path, ckpt_path = run_dir / "config.json", run_dir / "checkpoint.pt"
        if not config_path.exists() or not ckpt_path.exists():
            raise FileNotFoundError(f"{run_dir} has no config.json and checkpoint.pt to resume")
        fields = json.loads(config_path.read_text())
        fields["hidden_sizes"] = tuple(fields["hidden_sizes"])
        trainer = cls(ACPPOConfig(**fields), run_dir)
        state = torch.load(ckpt_path, weights_only=False)
        trainer.model.load_state_dict(state["model"])
        trainer.model.load_optimizer_state(state["optimizers"])
        trainer.generator.set_state(state["generator"])
        trainer.order_rng.bit_generator.state = state["order_rng"]
        trainer.iteration, trainer.global_step = state["iteration"], state["global_step"]
        trainer._obs = state["obs"]
        trainer._recent_returns = state["recent_returns"]
        if state["env"] is not None:
            trainer.env.set_state(state["env"])
        elif trainer.iteration:
            raise ValueError("this env cannot be checkpointed mid-run (no get_state)")
        trainer._truncate_metrics()
        return trainer

    def _truncate_metrics(self) -> None:
        path = self.run_dir / "metrics.csv"
        if not path.exists():
            return
        with path.open() as f:
            reader = csv.DictReader(f)
            rows, fieldnames = list(reader), reader.fieldnames
        if not fieldnames:
            path.unlink()
            return
        # A row cut short by a kill mid-write has missing (None) fields: it is dropped too.
        kept = [
            r
            for r in rows
            if None not in r.values()
            and None not in r
            and r["iteration"].isdigit()
            and int(r["iteration"]) <= self.iteration
        ]
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fieldnames)
            writer.writeheader()
            writer.writerows(kept)
        os.replace(tmp, path)

    # -- the loop -------------------------------------------------------------------------------

    def _padded(self, obs: dict[str, np.ndarray]) -> torch.Tensor:
        return torch.as_tensor(self.env.pad_observations(obs), dtype=torch.float32)

    def collect(self) -> tuple[Batch, list[float]]:
        """One rollout of ``rollout_length`` steps from every env, and GAE (time-limit aware)."""
        cfg, env, model = self.cfg, self.env, self.model
        t_len, n, a = cfg.rollout_length, cfg.num_envs, self.n_agents
        obs_buf = torch.zeros((t_len, n, a, self.obs_dim))
        act_buf = torch.zeros((t_len, n, a, self.act_dim))
        logp_buf = torch.zeros((t_len, n, a))
        val_buf = torch.zeros((t_len, n, a))
        final_val = torch.zeros((t_len, n, a))
        rew_buf = torch.zeros((t_len, n))
        term_buf = torch.zeros((t_len, n), dtype=torch.bool)
        trunc_buf = torch.zeros((t_len, n), dtype=torch.bool)
        finished: list[float] = []
        obs = self._obs
        for t in range(t_len):
            actions, logp = model.act(obs, self.generator)
            obs_buf[t], act_buf[t], logp_buf[t] = obs, actions, logp
            val_buf[t] = model.value(obs)
            clipped = self.bounds.clip(actions.numpy().astype(np.float64))
            next_obs, rewards, terminated, truncated, infos = env.step(clipped)
            rew_buf[t] = torch.as_tensor(rewards, dtype=torch.float32)
            term_buf[t] = torch.as_tensor(terminated)
            trunc_buf[t] = torch.as_tensor(truncated)
            if "_final_obs" in infos:
                done = infos["_final_obs"]
                final = self._padded(infos["final_obs"])
                final_val[t] = model.value(final)
                finished.extend(float(r) for r in infos["episode_return"][done])
            obs = self._padded(next_obs)
        self._obs = obs
        advantages, returns = compute_gae(
            rew_buf,
            val_buf,
            term_buf,
            trunc_buf,
            model.value(obs),
            cfg.gamma,
            cfg.gae_lambda,
            final_values=final_val,
        )
        batch = Batch(
            obs=obs_buf.reshape(t_len * n, a, -1),
            actions=act_buf.reshape(t_len * n, a, -1),
            log_probs=logp_buf.reshape(t_len * n, a),
            advantages=advantages.reshape(t_len * n, a).float(),
            returns=returns.reshape(t_len * n, a).float(),
        )
        return batch, finished

    def train(self, max_iterations: int | None = None) -> dict[str, Any]:
        """Run the remaining iterations; returns the final evaluation.

        ``max_iterations`` (counted from the start of the run, not of this call) stops the run
        early after that iteration: a checkpoint is written there, no evaluation or plot is made,
        and ``{"iteration": ..., "complete": False}`` is returned; ``Trainer.resume`` continues
        it exactly as if it had never stopped.
        """
        cfg = self.cfg
        stop = self.num_iterations
        if max_iterations is not None:
            if isinstance(max_iterations, bool) or not isinstance(max_iterations, int):
                raise ValueError(f"max_iterations must be an int, got {max_iterations!r}")
            stop = min(stop, max_iterations)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        config = dataclasses.asdict(cfg)
        (self.run_dir / "config.json").write_text(json.dumps(config, indent=2))
        if self._obs is None:
            obs, _ = self.env.reset(seed=cfg.seed)
            self._obs = self._padded(obs)
        logger = MetricsLogger(self.run_dir)
        progress = _progress(cfg, self.num_iterations, self.iteration)
        start, start_step = time.perf_counter(), self.global_step
        while self.iteration < stop:
            batch, finished = self.collect()
            if cfg.agent_order == "random":
                order = torch.as_tensor(self.order_rng.permutation(self.n_agents))
            else:
                order = torch.arange(self.n_agents)
            try:
                metrics = self.model.update(batch, order, self.generator)
            except FloatingPointError as err:
                ckpt = self.run_dir / "checkpoint.pt"
                last = (
                    f"the last good checkpoint is {ckpt}"
                    if ckpt.exists()
                    else f"no checkpoint has been written yet in {self.run_dir}"
                )
                raise FloatingPointError(
                    f"{err} at iteration {self.iteration + 1}; {last}"
                ) from err
            self.iteration += 1
            self.global_step += self.batch_size
            self._recent_returns = (self._recent_returns + finished)[-20:]
            elapsed = time.perf_counter() - start
            metrics.update(
                {
                    "iteration": self.iteration,
                    "global_step": self.global_step,
                    "charts/episodic_return": float(np.mean(finished)) if finished else math.nan,
                    "charts/recent_return": (
                        float(np.mean(self._recent_returns)) if self._recent_returns else math.nan
                    ),
                    "charts/SPS": (self.global_step - start_step) / max(elapsed, 1e-9),
                    "time/elapsed": elapsed,
                }
            )
            logger.log(metrics)
            if progress is not None:
                progress.update(1)
                progress.set_postfix(
                    SPS=f"{metrics['charts/SPS']:.0f}", ret=f"{metrics['charts/recent_return']:.1f}"
                )
            if self.iteration % cfg.checkpoint_every == 0 or self.iteration == stop:
                self.checkpoint()
        if progress is not None:
            progress.close()
        logger.close()
        if self.iteration < self.num_iterations:
            return {"iteration": self.iteration, "complete": False}
        result = self.evaluate(cfg.eval_episodes)
        (self.run_dir / "eval.json").write_text(json.dumps(result, indent=2))
        plot_learning_curve(self.run_dir)
        return result

    @torch.no_grad()
    def evaluate(self, episodes: int) -> dict[str, Any]:
        """Mean team return of the deterministic policy over ``episodes`` fresh episodes."""
        if episodes == 0:
            return {"episodes": 0}
        env = make_env(self.cfg, num_envs=min(episodes, 8))
        obs, _ = env.reset(seed=self.cfg.seed + 10_000)
        returns: list[float] = []
        while len(returns) < episodes:
            actions, _ = self.model.act(self._padded_of(env, obs), deterministic=True)
            obs, _, _, _, infos = env.step(self.bounds.clip(actions.numpy().astype(np.float64)))
            if "_final_obs" in infos:
                returns.extend(float(r) for r in infos["episode_return"][infos["_final_obs"]])
        returns = returns[:episodes]
        return {
            "episodes": episodes,
            "mean_return": float(np.mean(returns)),
            "std_return": float(np.std(returns)),
        }

    @staticmethod
    def _padded_of(env, obs) -> torch.Tensor:
        return torch.as_tensor(env.pad_observations(obs), dtype=torch.float32)


class MetricsLogger:
    """Appends one CSV row per iteration; mirrors scalars to TensorBoard when installed."""

    def __init__(self, run_dir: Path) -> None:
        self.path = run_dir / "metrics.csv"
        self._fields: list[str] | None = None
        if self.path.exists():
            with self.path.open() as f:
                self._fields = next(csv.reader(f), None)
        try:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(run_dir / "tensorboard"))
        except ImportError:  # tensorboard is optional
            self._tb = None

    def log(self, metrics: dict[str, float]) -> None:
        if self._fields is None:
            self._fields = list(metrics)
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(self._fields)
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([metrics.get(k, "") for k in self._fields])
        if self._tb is not None:
            step = int(metrics["global_step"])
            for key, value in metrics.items():
                if key not in ("iteration", "global_step") and math.isfinite(value):
                    self._tb.add_scalar(key, value, step)

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()


def plot_learning_curve(run_dir: Path) -> Path | None:
    """``learning_curve.png``: episodic return against env steps (needs matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    with (run_dir / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    steps = [int(r["global_step"]) for r in rows]
    returns = [float(r["charts/recent_return"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, returns)
    ax.set_xlabel("env steps")
    ax.set_ylabel("episodic return (last 20 episodes)")
    ax.set_title(run_dir.name)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = run_dir / "learning_curve.png"
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _progress(cfg: ACPPOConfig, total: int, done: int):
    if not cfg.progress:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=done, unit="it", desc=f"{cfg.algo} {cfg.env}")
