"""The training loop of every algorithm: collect a batch from a vector env, update, log,
checkpoint.

The algorithm is picked by ``cfg.algo`` from :mod:`acppo.registry`; the contract between the two is
:class:`acppo.algorithm.Algorithm`.

Outputs go to the run directory: ``config.json``, ``metrics.csv`` (one row per iteration,
CleanRL-style names ``charts/...`` and ``losses/...``), TensorBoard events when tensorboard is
installed, ``checkpoint.pt`` (written atomically every ``checkpoint_every`` iterations) and,
at the end, ``learning_curve.png`` and ``eval.json``.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib
import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acppo.algorithm import EnvSpec
from acppo.config import TrainConfig
from acppo.gae import compute_gae
from acppo.memory import keep_freed_memory
from acppo.networks import frozen_weights
from acppo.registry import algorithm
from acppo.storage import Batch, RolloutBuffer

TIMING_KEYS = ("charts/SPS", "time/elapsed")
"""Metrics that depend on wall time (everything else is reproducible for a fixed seed)."""


def make_env(cfg: TrainConfig, num_envs: int | None = None, seed_offset: int = 0):
    """The vector env of the task: the fast path for mamujoco_pz scenarios, the generic
    ParallelEnv adapter for the matrix game and for ``module:callable`` entry points."""
    import mamujoco_pz
    from mamujoco_pz import matrix_game_v0

    n = cfg.num_envs if num_envs is None else num_envs
    if cfg.env == "matrix_game":
        return mamujoco_pz.vectorize(matrix_game_v0.parallel_env, n)
    if ":" in cfg.env:
        return mamujoco_pz.vectorize(env_factory(cfg.env), n)
    return mamujoco_pz.vector_env(
        cfg.env,
        cfg.agent_conf,
        cfg.agent_obsk,
        num_envs=n,
        num_threads=cfg.num_threads,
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


def default_run_dir(cfg: TrainConfig) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    scenario = cfg.env.replace(":", "-")  # an entry point: module-callable
    named = cfg.env != "matrix_game" and ":" not in cfg.env
    conf = f"-{cfg.agent_conf}".replace("|", "_") if named else ""
    return Path("runs") / f"{scenario}{conf}__{cfg.algo}__{cfg.seed}__{stamp}"


class Trainer:
    """One run. ``Trainer(cfg).train()``, or ``Trainer.resume(run_dir).train()``."""

    def __init__(self, cfg: TrainConfig, run_dir: str | os.PathLike | None = None) -> None:
        self.cfg = cfg.validate()
        spec_entry = algorithm(cfg.algo)
        if not isinstance(cfg, spec_entry.config_class()):
            raise ValueError(
                f"algo {cfg.algo!r} needs a {spec_entry.config_class().__name__}, got a "
                f"{type(cfg).__name__}; build it with acppo.config.preset(..., algo={cfg.algo!r})"
            )
        self.run_dir = Path(run_dir or cfg.run_dir or default_run_dir(cfg))
        self.env = make_env(cfg)
        self.spec = EnvSpec.from_env(self.env)
        self.n_agents = self.spec.n_agents
        self.obs_dim, self.act_dim = self.spec.obs_dim, self.spec.act_dim
        torch.set_num_threads(cfg.torch_threads)
        keep_freed_memory()  # large update tensors otherwise page-fault on every epoch
        torch.manual_seed(cfg.seed)
        self.model = spec_entry.model_class()(cfg, self.spec)
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.order_rng = np.random.default_rng(cfg.seed)
        self.iteration = 0
        self.global_step = 0
        self.batch_size = cfg.workers * cfg.num_envs * cfg.rollout_length
        # With workers > 1, acppo.distributed.RayRollouts collects (started in train()).
        self.rollouts = None
        self._rollouts_state: dict | None = None
        self.num_iterations = cfg.total_steps // self.batch_size
        self._obs: torch.Tensor | None = None
        self._state: torch.Tensor | None = None
        self._recent_returns: list[float] = []

    # -- checkpoints ----------------------------------------------------------------------------

    def checkpoint(self) -> None:
        """Write ``checkpoint.pt`` atomically (a temp file, then an ``os.replace``)."""
        state = {
            "iteration": self.iteration,
            "global_step": self.global_step,
            "model": self.model.state_dict(),
            "optimizers": self.model.optimizer_state(),
            "extra": self.model.extra_state(),
            "generator": self.generator.get_state(),
            "order_rng": self.order_rng.bit_generator.state,
            "obs": self._obs,
            "state": self._state,
            "recent_returns": self._recent_returns,
            "rollouts": self.rollouts.get_state() if self.rollouts is not None else None,
        }
        state["env"], state["env_unsaved"] = env_state(self.env)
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
        trainer = cls(load_config(config_path), run_dir)
        state = torch.load(ckpt_path, weights_only=False)
        trainer.model.load_state_dict(state["model"])
        trainer.model.load_optimizer_state(state["optimizers"])
        trainer.model.load_extra_state(state["extra"])
        trainer.generator.set_state(state["generator"])
        trainer.order_rng.bit_generator.state = state["order_rng"]
        trainer.iteration, trainer.global_step = state["iteration"], state["global_step"]
        trainer._obs, trainer._state = state["obs"], state["state"]
        trainer._recent_returns = state["recent_returns"]
        if state["env"] is not None:
            trainer.env.set_state(state["env"])
        elif trainer.iteration:
            reason = state.get("env_unsaved") or "it has no get_state"
            raise ValueError(
                f"{run_dir} cannot be resumed mid-run: the env's state was not saved ({reason})"
            )
        trainer._rollouts_state = state.get("rollouts")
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

    def _env_state(self) -> torch.Tensor:
        return torch.as_tensor(self.env.state(), dtype=torch.float32)

    def collect(self) -> tuple[Batch, list[float]]:
        """One rollout of ``rollout_length`` steps from every env; for on-policy algorithms also
        the values and GAE (time-limit aware: a truncated episode bootstraps from the value of
        its final observation). The weights are frozen meanwhile (``frozen_weights``)."""
        with frozen_weights():
            return self._collect()

    def _collect(self) -> tuple[Batch, list[float]]:
        cfg, env, model = self.cfg, self.env, self.model
        on_policy = model.on_policy
        buf = RolloutBuffer(
            cfg.rollout_length,
            cfg.num_envs,
            self.n_agents,
            self.obs_dim,
            self.act_dim,
            self.spec.state_dim,
        )
        finished: list[float] = []
        obs, state = self._obs, self._state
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
            clipped = self.spec.clip(actions.numpy().astype(np.float64))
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
        self._obs, self._state = obs, state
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
            self._obs, self._state = self._padded(obs), self._env_state()
        if cfg.workers > 1 and self.rollouts is None:
            from acppo.distributed import RayRollouts

            self.rollouts = RayRollouts(self, state=self._rollouts_state)
        logger = MetricsLogger(self.run_dir)
        progress = _progress(cfg, self.num_iterations, self.iteration)
        start, start_step = time.perf_counter(), self.global_step
        while self.iteration < stop:
            if self.rollouts is not None:
                batch, finished = self.rollouts.collect(self.model)
            else:
                batch, finished = self.collect()
            metrics = self.update(batch)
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
        if self.rollouts is not None:
            self.rollouts.close()
            self.rollouts = None
        if self.iteration < self.num_iterations:
            return {"iteration": self.iteration, "complete": False}
        result = self.evaluate(cfg.eval_episodes)
        (self.run_dir / "eval.json").write_text(json.dumps(result, indent=2))
        plot_learning_curve(self.run_dir)
        if cfg.video:
            from acppo.evaluation import VideoUnavailable, record_video

            try:
                result["video"] = record_video(self, self.run_dir / "video.mp4")
            except VideoUnavailable as err:
                result["video"] = f"skipped: {err}"
                print(f"video skipped: {err}")
        return result

    def update(self, batch: Batch) -> dict[str, float]:
        """The model's update on ``batch`` with this iteration's agent order, on
        ``update_threads`` torch threads; returns its metrics.

        A non-finite loss (``FloatingPointError`` from the model) is re-raised naming the
        iteration and the last good checkpoint.
        """
        cfg = self.cfg
        # Algorithms without an agent order (MADDPG) get the fixed one.
        if getattr(cfg, "agent_order", "fixed") == "random":
            order = torch.as_tensor(self.order_rng.permutation(self.n_agents))
        else:
            order = torch.arange(self.n_agents)
        threads = cfg.update_threads or cfg.torch_threads
        torch.set_num_threads(threads)
        try:
            return self.model.update(batch, order, self.generator)
        except FloatingPointError as err:
            ckpt = self.run_dir / "checkpoint.pt"
            last = (
                f"the last good checkpoint is {ckpt}"
                if ckpt.exists()
                else f"no checkpoint has been written yet in {self.run_dir}"
            )
            raise FloatingPointError(f"{err} at iteration {self.iteration + 1}; {last}") from err
        finally:
            torch.set_num_threads(cfg.torch_threads)

    @torch.no_grad()
    @frozen_weights()
    def evaluate(self, episodes: int) -> dict[str, Any]:
        """Mean team return of the deterministic policy over ``episodes`` fresh episodes."""
        if episodes == 0:
            return {"episodes": 0}
        env = make_env(self.cfg, num_envs=min(episodes, 8))
        obs, _ = env.reset(seed=self.cfg.seed + 10_000)
        returns: list[float] = []
        while len(returns) < episodes:
            state = torch.as_tensor(env.state(), dtype=torch.float32)
            actions, _ = self.model.act(self._padded_of(env, obs), state, deterministic=True)
            obs, _, _, _, infos = env.step(self.spec.clip(actions.numpy().astype(np.float64)))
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


def load_config(path: str | os.PathLike) -> TrainConfig:
    """The config a run saved in ``config.json``, as its algorithm's config class."""
    fields = json.loads(Path(path).read_text())
    fields["hidden_sizes"] = tuple(fields["hidden_sizes"])
    config_class = algorithm(fields["algo"]).config_class()
    return config_class(**fields)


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
    title = run_dir.name
    config_path = run_dir / "config.json"
    if config_path.exists():
        c = json.loads(config_path.read_text())
        task = c["env"] if c["env"] == "matrix_game" else f"{c['env']} {c['agent_conf']}"
        title = f"{task}, {c['algo']}, seed {c['seed']}, {c['total_steps']:,} steps"
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = run_dir / "learning_curve.png"
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _progress(cfg: TrainConfig, total: int, done: int):
    if not cfg.progress:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=done, unit="it", desc=f"{cfg.algo} {cfg.env}")
