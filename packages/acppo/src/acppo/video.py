"""Videos of a deterministic policy.

Videos need MuJoCo rendering (``MUJOCO_GL=egl`` on a headless machine) and ``imageio`` with
``imageio-ffmpeg`` for ``.mp4`` (``.gif`` needs only ``imageio``). Where any of these is missing,
or the task has no picture (the matrix game), :func:`record_video` raises
:class:`VideoUnavailable` saying why: a video is an optional extra of a run, never its failure.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acppo.envs import make_render_env

__all__ = ["VideoUnavailable", "record_video"]


class VideoUnavailable(RuntimeError):
    """Recording is not possible here (no renderer, no writer, or a task without a picture)."""


def _writer(path: Path) -> Any:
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
def record_video(run: Any, path: str | os.PathLike, max_steps: int | None = None) -> str:
    """Record one deterministic episode of ``run.model`` to ``path`` (``.mp4`` or ``.gif``).

    ``run`` is anything with the run's ``cfg``, ``model`` and ``spec`` (a
    :class:`~acppo.trainer.Trainer`, or :func:`acppo.evaluation.load_run`'s result). Returns a
    one-line description of what was written; raises :class:`VideoUnavailable` with the reason
    when recording is impossible here.
    """
    cfg, spec = run.cfg, run.spec
    path = Path(path)
    env, why = make_render_env(cfg)
    if env is None:
        raise VideoUnavailable(why)
    frames: list[np.ndarray] = []
    try:
        imageio = _writer(path)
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
                _pad(obs, env.possible_agents, spec.obs_dim), dtype=torch.float32
            )[None]
            state = torch.as_tensor(env.state(), dtype=torch.float32)[None]
            actions, _ = run.model.act(padded, state, deterministic=True)
            clipped = spec.clip(actions.numpy().astype(np.float64))[0]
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
