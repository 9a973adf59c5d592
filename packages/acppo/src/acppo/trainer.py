"""The training loop of every algorithm: collect a batch, update, log, checkpoint.

The algorithm is picked by ``cfg.algo`` from :mod:`acppo.registry`; the contract between the two is
:class:`acppo.algorithm.Algorithm`. Collection is :class:`acppo.rollout.Rollout` (in this process)
or :class:`acppo.distributed.RayRollouts` (``workers > 1``).

Outputs go to the run directory (:mod:`acppo.runs`): ``config.json``, ``metrics.csv`` (one row
per iteration, CleanRL-style names ``charts/...`` and ``losses/...``), TensorBoard events when
tensorboard is installed, ``checkpoint.pt`` (written atomically every ``checkpoint_every``
iterations) and, at the end, ``learning_curve.png`` and ``eval.json``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acppo import envs
from acppo.algorithm import EnvSpec
from acppo.config import TrainConfig
from acppo.envs import make_env
from acppo.evaluation import evaluate
from acppo.memory import keep_freed_memory
from acppo.registry import build_model, check_config
from acppo.rollout import Rollout
from acppo.runs import (
    MetricsLogger,
    RunError,
    RunLock,
    check_unchanged,
    default_run_dir,
    error_summary,
    plot_learning_curve,
    read_run,
    refuse_earlier_run,
    truncate_metrics,
    write_checkpoint,
)
from acppo.storage import Batch
from acppo.video import VideoUnavailable, record_video

__all__ = ["RESUME_FIELDS", "TIMING_KEYS", "Trainer"]

TIMING_KEYS = ("charts/SPS", "time/elapsed")
"""Metrics that depend on wall time (everything else is reproducible for a fixed seed)."""

RESUME_FIELDS = ("total_steps", "eval_episodes", "video", "progress")
"""The config fields a resume may change (:meth:`Trainer.resume`); the rest are the run's."""


class Trainer:
    """One run. ``Trainer(cfg).train()``, or ``Trainer.resume(run_dir).train()``."""

    def __init__(self, cfg: TrainConfig, run_dir: str | os.PathLike | None = None) -> None:
        check_config(cfg)
        self.cfg = cfg
        self.run_dir = Path(run_dir or cfg.run_dir or default_run_dir(cfg))
        self.env = make_env(cfg)
        self.spec = EnvSpec.from_env(self.env)
        self.n_agents = self.spec.n_agents
        self.obs_dim, self.act_dim = self.spec.obs_dim, self.spec.act_dim
        torch.set_num_threads(cfg.torch_threads)
        keep_freed_memory()  # large update tensors otherwise page-fault on every epoch
        self.model = build_model(cfg, self.spec)
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.rollout = Rollout(cfg, self.env, self.model, self.spec, self.generator)
        self.order_rng = np.random.default_rng(cfg.seed)
        self.iteration = 0
        self.global_step = 0
        self.batch_size = cfg.workers * cfg.num_envs * cfg.rollout_length
        # With workers > 1, acppo.distributed.RayRollouts collects (started in train()).
        self.ray_rollouts = None
        self._ray_state: dict | None = None
        self.num_iterations = cfg.total_steps // self.batch_size
        self._recent_returns: list[float] = []
        self.last_checkpoint: int | None = None
        """The iteration of the last checkpoint written or resumed from (None: none yet)."""
        self._resumed_from: tuple | None = None  # the checkpoint file read by resume()
        self._fresh = True  # a new run that has not written its directory yet

    # -- checkpoints ----------------------------------------------------------------------------

    def checkpoint(self) -> None:
        """Write ``checkpoint.pt`` atomically."""
        state = {
            "iteration": self.iteration,
            "global_step": self.global_step,
            "model": self.model.state_dict(),
            "optimizers": self.model.optimizer_state(),
            "extra": self.model.extra_state(),
            "order_rng": self.order_rng.bit_generator.state,
            "recent_returns": self._recent_returns,
            "rollouts": self.ray_rollouts.get_state() if self.ray_rollouts is not None else None,
            **self.rollout.get_state(),  # env, env_unsaved, generator, obs, state
        }
        write_checkpoint(self.run_dir / "checkpoint.pt", state)
        self.last_checkpoint = self.iteration

    @classmethod
    def resume(cls, run_dir: str | os.PathLike, **changes: Any) -> Trainer:
        """Continue a run from its last checkpoint, exactly; reads the run and changes nothing
        in it (``train`` drops the metrics rows after the checkpoint).

        ``changes`` may set the fields of :data:`RESUME_FIELDS`: a new budget ``total_steps``
        (at least the steps already done; a finished run continues to it), ``eval_episodes``,
        ``video``, ``progress``. Every other field is the run's. A run directory that is
        missing or damaged is a :class:`acppo.runs.RunError` naming the file; a change that is
        not allowed a ValueError.
        """
        run_dir = Path(run_dir)
        fixed = sorted(set(changes) - set(RESUME_FIELDS))
        if fixed:
            raise ValueError(
                f"{', '.join(fixed)} cannot change on resume (the run's config.json fixes it); "
                f"only {', '.join(RESUME_FIELDS)} can"
            )
        cfg, state, stamp = read_run(run_dir)
        ckpt_path = run_dir / "checkpoint.pt"
        done = state["global_step"]
        steps = changes.get("total_steps", cfg.total_steps)
        if isinstance(steps, int) and not isinstance(steps, bool) and steps < done:
            raise ValueError(
                f"total_steps {steps} is below the {done} steps {run_dir} has done; a resumed "
                f"run can only keep or extend its budget"
            )
        trainer = cls(dataclasses.replace(cfg, **changes), run_dir)
        if state.get("env") is None and state["iteration"]:
            reason = state.get("env_unsaved") or "it has no get_state"
            raise RunError(
                f"{ckpt_path} holds no env state ({reason}): the run cannot resume mid-run, "
                "only start again"
            )
        try:
            trainer.model.load_state_dict(state["model"])
            trainer.model.load_optimizer_state(state["optimizers"])
            trainer.model.load_extra_state(state["extra"])
            trainer.order_rng.bit_generator.state = state["order_rng"]
            trainer._recent_returns = state["recent_returns"]
            trainer.rollout.set_state(state)
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise RunError(
                f"{ckpt_path} does not fit the run's config.json ({error_summary(err)})"
            ) from err
        trainer.iteration, trainer.global_step = state["iteration"], state["global_step"]
        trainer.last_checkpoint = trainer.iteration
        trainer._ray_state = state.get("rollouts")
        trainer._resumed_from = stamp
        return trainer

    # -- the loop -------------------------------------------------------------------------------

    def collect(self) -> tuple[Batch, list[float]]:
        """One rollout of the trainer's own envs (see :meth:`acppo.rollout.Rollout.collect`)."""
        return self.rollout.collect()

    def train(
        self, max_iterations: int | None = None, *, handle_signals: bool = False
    ) -> dict[str, Any]:
        """Run the remaining iterations; returns the final evaluation.

        ``max_iterations`` (counted from the start of the run, not of this call) stops the run
        early after that iteration: a checkpoint is written there, no evaluation or plot is made,
        and ``{"iteration": ..., "complete": False}`` is returned; ``Trainer.resume`` continues
        it exactly as if it had never stopped.

        With ``handle_signals`` (the job script; main thread only) a first SIGINT or SIGTERM
        during the iterations stops the same way after the current iteration and returns
        ``{"iteration": ..., "complete": False, "signal": "SIGINT"}``; a second one raises
        ``KeyboardInterrupt`` at once (the last checkpoint stays valid).

        The run directory is locked for the call (:class:`acppo.runs.RunLock`): a second
        process on it gets a :class:`acppo.runs.RunError` naming the PID that holds it.
        """
        cfg = self.cfg
        stop = self.num_iterations
        if max_iterations is not None:
            if isinstance(max_iterations, bool) or not isinstance(max_iterations, int):
                raise ValueError(f"max_iterations must be an int, got {max_iterations!r}")
            stop = min(stop, max_iterations)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        lock = RunLock(self.run_dir)
        lock.acquire()  # first: a directory another process trains in is refused as in use
        try:
            if self._fresh and self._resumed_from is None:
                refuse_earlier_run(self.run_dir)
            self._fresh = False
            if self._resumed_from is not None:
                check_unchanged(self.run_dir / "checkpoint.pt", self._resumed_from)
                truncate_metrics(self.run_dir, self.iteration)
                self._resumed_from = None
            config = dataclasses.asdict(cfg)
            (self.run_dir / "config.json").write_text(json.dumps(config, indent=2))
            if not self.rollout.started:
                self.rollout.reset(cfg.seed)
                _, unsaved = envs.env_state(self.env)
                if unsaved is not None:
                    warnings.warn(
                        f"env {cfg.env!r}: checkpoints cannot hold the env's state ({unsaved}); "
                        "this run cannot be resumed if it stops before the end",
                        stacklevel=2,
                    )
            signals = _StopOnSignals() if handle_signals else contextlib.nullcontext()
            with signals:
                self._iterate(stop, signals)
            if self.iteration < self.num_iterations:
                stopped = {"iteration": self.iteration, "complete": False}
                if getattr(signals, "received", None):
                    stopped["signal"] = signals.received
                return stopped
            return self._finish()
        finally:
            lock.release()

    def _iterate(self, stop: int, signals: Any) -> None:
        """Iterations until ``stop`` or a stop signal, checkpointing as configured and at the
        last one."""
        cfg = self.cfg
        if cfg.workers > 1 and self.ray_rollouts is None:
            from acppo.distributed import RayRollouts

            self.ray_rollouts = RayRollouts(cfg, state=self._ray_state)
        logger = MetricsLogger(self.run_dir)
        progress = _progress(cfg, self.num_iterations, self.iteration)
        start, start_step = time.perf_counter(), self.global_step
        try:
            while self.iteration < stop:
                if self.ray_rollouts is not None:
                    batch, finished = self.ray_rollouts.collect(self.model)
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
                        "charts/episodic_return": (
                            float(np.mean(finished)) if finished else math.nan
                        ),
                        "charts/recent_return": (
                            float(np.mean(self._recent_returns))
                            if self._recent_returns
                            else math.nan
                        ),
                        "charts/SPS": (self.global_step - start_step) / max(elapsed, 1e-9),
                        "time/elapsed": elapsed,
                    }
                )
                logger.log(metrics)
                if progress is not None:
                    progress.update(1)
                    progress.set_postfix(
                        SPS=f"{metrics['charts/SPS']:.0f}",
                        ret=f"{metrics['charts/recent_return']:.1f}",
                    )
                stopping = getattr(signals, "received", None) is not None
                if self.iteration % cfg.checkpoint_every == 0 or self.iteration == stop or stopping:
                    self.checkpoint()
                if stopping:
                    break
        finally:
            if progress is not None:
                progress.close()
            logger.close()
            if self.ray_rollouts is not None:
                self.ray_rollouts.close()
                self.ray_rollouts = None

    def _finish(self) -> dict[str, Any]:
        """The end of a complete run: ``eval.json``, the learning curve and the video."""
        cfg = self.cfg
        result = self.evaluate(cfg.eval_episodes)
        (self.run_dir / "eval.json").write_text(json.dumps(result, indent=2))
        plot_learning_curve(self.run_dir)
        if cfg.video:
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

    def evaluate(self, episodes: int) -> dict[str, Any]:
        """Mean team return of the deterministic policy over ``episodes`` fresh episodes."""
        return evaluate(self.cfg, self.model, self.spec, episodes)


def _progress(cfg: TrainConfig, total: int, done: int):
    if not cfg.progress:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=done, unit="it", desc=f"{cfg.algo} {cfg.env}")


class _StopOnSignals:
    """SIGINT and SIGTERM handlers for :meth:`Trainer.train`: the first signal is recorded in
    ``received`` (the loop stops after its iteration); a second one raises KeyboardInterrupt.
    Outside the main thread (where handlers cannot be set) nothing is changed."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signal.Signals(signum).name
        # os.write: safe inside a handler, unlike print (which may be mid-write).
        os.write(
            2, f"\n{self.received}: stopping after this iteration; again to stop at once\n".encode()
        )

    def __enter__(self) -> _StopOnSignals:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}
