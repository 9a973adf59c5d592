"""Evaluate a policy: the deterministic team return over fresh episodes.

``python -m acppo.evaluation RUN_DIR [--episodes 32] [--video PATH]`` (also the ``acppo-eval``
command and ``examples/eval.py``) loads ``RUN_DIR/checkpoint.pt`` without touching the run's
files, prints the mean deterministic team return and, with ``--video``, records one episode
(:mod:`acppo.video`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acppo.algorithm import Algorithm, EnvSpec
from acppo.config import TrainConfig
from acppo.envs import make_env
from acppo.networks import frozen_weights
from acppo.registry import build_model
from acppo.rollout import padded_observations
from acppo.runs import load_config, read_checkpoint
from acppo.video import VideoUnavailable, record_video

__all__ = ["LoadedRun", "evaluate", "load_run", "main"]


@torch.no_grad()
@frozen_weights()
def evaluate(cfg: TrainConfig, model: Algorithm, spec: EnvSpec, episodes: int) -> dict[str, Any]:
    """Mean team return of ``model``'s deterministic policy over ``episodes`` fresh episodes
    (envs seeded from ``cfg.seed + 10_000``)."""
    if episodes == 0:
        return {"episodes": 0}
    env = make_env(cfg, num_envs=min(episodes, 8))
    obs, _ = env.reset(seed=cfg.seed + 10_000)
    returns: list[float] = []
    while len(returns) < episodes:
        state = torch.as_tensor(env.state(), dtype=torch.float32)
        actions, _ = model.act(padded_observations(env, obs), state, deterministic=True)
        obs, _, _, _, infos = env.step(spec.clip(actions.numpy().astype(np.float64)))
        if "_final_obs" in infos:
            returns.extend(float(r) for r in infos["episode_return"][infos["_final_obs"]])
    returns = returns[:episodes]
    return {
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
    }


@dataclass
class LoadedRun:
    """A run's config and the model of its last checkpoint."""

    cfg: TrainConfig
    model: Algorithm
    spec: EnvSpec
    iteration: int
    global_step: int

    def evaluate(self, episodes: int) -> dict[str, Any]:
        return evaluate(self.cfg, self.model, self.spec, episodes)


def load_run(run_dir: str | os.PathLike) -> LoadedRun:
    """The run's config and last checkpoint's weights; the run directory is left untouched."""
    run_dir = Path(run_dir)
    config_path, ckpt_path = run_dir / "config.json", run_dir / "checkpoint.pt"
    if not config_path.exists() or not ckpt_path.exists():
        raise FileNotFoundError(f"{run_dir} has no config.json and checkpoint.pt to evaluate")
    cfg = load_config(config_path)
    torch.set_num_threads(cfg.torch_threads)
    spec = EnvSpec.from_env(make_env(cfg, num_envs=1))
    model = build_model(cfg, spec)
    state = read_checkpoint(ckpt_path)
    model.load_state_dict(state["model"])
    return LoadedRun(cfg, model, spec, state["iteration"], state["global_step"])


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        prog="acppo-eval", description="Evaluate a run's last checkpoint (deterministic policy)."
    )
    parser.add_argument("run_dir", help="a run directory with config.json and checkpoint.pt")
    parser.add_argument("--episodes", type=int, default=32, help="evaluation episodes (32)")
    parser.add_argument(
        "--video", metavar="PATH", default=None, help="record one episode (.mp4/.gif)"
    )
    parser.add_argument("--video-steps", type=int, default=None, help="cap the video's length")
    args = parser.parse_args(argv)
    if args.episodes < 0:
        parser.error(f"--episodes must be >= 0, got {args.episodes}")
    try:
        run = load_run(args.run_dir)
    except (FileNotFoundError, ValueError) as err:
        sys.exit(f"error: {err}")
    result: dict[str, Any] = {"run_dir": str(args.run_dir), "iteration": run.iteration}
    result.update(run.evaluate(args.episodes))
    if args.video:
        try:
            result["video"] = record_video(run, args.video, args.video_steps)
        except VideoUnavailable as err:
            result["video"] = f"skipped: {err}"
            print(f"video skipped: {err}", file=sys.stderr)
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
