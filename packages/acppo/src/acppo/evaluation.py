"""Evaluate a trained run and record videos of its deterministic policy.

``python -m acppo.evaluation RUN_DIR [--episodes 32] [--video PATH]`` (also the ``acppo-eval``
command and ``examples/eval.py``) loads ``RUN_DIR/checkpoint.pt`` without touching the run's
files, prints the mean deterministic team return and, with ``--video``, records one episode.

Videos need MuJoCo rendering (``MUJOCO_GL=egl`` on a headless machine) and ``imageio`` with
``imageio-ffmpeg`` for ``.mp4`` (``.gif`` needs only ``imageio``). Where any of these is missing,
or the task has no picture (the matrix game), :func:`record_video` returns a message saying why
instead of raising: a video is an optional extra of a run, never its failure.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["VideoUnavailable", "load_run", "main", "record_video"]


class VideoUnavailable(RuntimeError):
    """Recording is not possible here (no renderer, no writer, or a task without a picture)."""


def load_run(run_dir: str | os.PathLike):
    """A :class:`acppo.trainer.Trainer` with the run's config and last checkpoint's weights.

    Unlike ``Trainer.resume`` it leaves the run directory untouched (no metrics truncation).
    """
    from acppo.trainer import Trainer, load_config

    run_dir = Path(run_dir)
    config_path, ckpt_path = run_dir / "config.json", run_dir / "checkpoint.pt"
    if not config_path.exists() or not ckpt_path.exists():
        raise FileNotFoundError(f"{run_dir} has no config.json and checkpoint.pt to evaluate")
    cfg = load_config(config_path)
    trainer = Trainer(cfg, run_dir)
    state = torch.load(ckpt_path, weights_only=False)
    trainer.model.load_state_dict(state["model"])
    trainer.iteration, trainer.global_step = state["iteration"], state["global_step"]
    return trainer


def _writer_check(path: Path) -> Any:
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise VideoUnavailable(
            "imageio is not installed (pip install imageio imageio-ffmpeg)"
        ) from None
    if path.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise VideoUnavailable(
                "writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg), or use a .gif path"
            ) from None
    return imageio


@torch.no_grad()
def record_video(trainer, path: str | os.PathLike, max_steps: int | None = None) -> str:
    """Record one deterministic episode of ``trainer.model`` to ``path`` (``.mp4`` or ``.gif``).

    Returns a one-line description of what was written; raises :class:`VideoUnavailable` with
    the reason when recording is impossible here.
    """
    import mamujoco_pz

    cfg = trainer.cfg
    path = Path(path)
    if cfg.env == "matrix_game":
        raise VideoUnavailable("the matrix game has no picture to record")
    imageio = _writer_check(path)
    env = mamujoco_pz.parallel_env(
        cfg.env,
        cfg.agent_conf,
        cfg.agent_obsk,
        render_mode="rgb_array",
        max_cycles=cfg.max_cycles,
    )
    frames: list[np.ndarray] = []
    try:
        obs, _ = env.reset(seed=cfg.seed + 20_000)
        try:
            frames.append(env.render())
        except Exception as err:  # no GL context: mujoco raises several kinds of errors
            raise VideoUnavailable(
                f"MuJoCo rendering is unavailable ({type(err).__name__}: {err}); on a headless "
                "machine set MUJOCO_GL=egl (or osmesa)"
            ) from err
        total, steps = 0.0, 0
        limit = max_steps if max_steps is not None else 10**9
        while env.agents and steps < limit:
            padded = torch.as_tensor(
                _pad(obs, env.possible_agents, trainer.obs_dim), dtype=torch.float32
            )[None]
            state = torch.as_tensor(env.state(), dtype=torch.float32)[None]
            actions, _ = trainer.model.act(padded, state, deterministic=True)
            clipped = trainer.spec.clip(actions.numpy().astype(np.float64))[0]
            action_dict = {
                agent: clipped[i, : env.action_space(agent).shape[0]]
                for i, agent in enumerate(env.possible_agents)
            }
            obs, rewards, _, _, _ = env.step(action_dict)
            total += float(next(iter(rewards.values()))) if rewards else 0.0
            steps += 1
            frames.append(env.render())
    finally:
        env.close()
    fps = env.metadata.get("render_fps", 30)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":  # Pillow's GIF writer takes a frame duration in ms
        imageio.mimsave(path, frames, duration=1000 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps)
    return f"{path}: {len(frames)} frames at {fps} fps, episode return {total:.1f}"


def _pad(obs: dict[str, np.ndarray], agents: list[str], width: int) -> np.ndarray:
    out = np.zeros((len(agents), width))
    for i, agent in enumerate(agents):
        out[i, : len(obs[agent])] = obs[agent]
    return out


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
        trainer = load_run(args.run_dir)
    except (FileNotFoundError, ValueError) as err:
        sys.exit(f"error: {err}")
    result: dict[str, Any] = {"run_dir": str(args.run_dir), "iteration": trainer.iteration}
    result.update(trainer.evaluate(args.episodes))
    if args.video:
        try:
            result["video"] = record_video(trainer, args.video, args.video_steps)
        except VideoUnavailable as err:
            result["video"] = f"skipped: {err}"
            print(f"video skipped: {err}", file=sys.stderr)
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
