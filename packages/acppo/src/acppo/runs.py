"""A run directory's files: ``config.json``, ``checkpoint.pt``, ``metrics.csv`` (and its
TensorBoard mirror) and ``learning_curve.png``.

Writes are atomic (a temp file, then ``os.replace``), so a run killed at any moment leaves the
last complete checkpoint and whole metric rows behind.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import torch

from acppo.config import TrainConfig
from acppo.envs import task_label
from acppo.registry import algorithm

__all__ = [
    "MetricsLogger",
    "default_run_dir",
    "load_config",
    "plot_learning_curve",
    "read_checkpoint",
    "truncate_metrics",
    "write_checkpoint",
]


def default_run_dir(cfg: TrainConfig) -> Path:
    """``runs/<task>__<algo>__<seed>__<time>``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    task = task_label(cfg, sep="-").replace(":", "-").replace("|", "_")
    return Path("runs") / f"{task}__{cfg.algo}__{cfg.seed}__{stamp}"


def load_config(path: str | os.PathLike) -> TrainConfig:
    """The config a run saved in ``config.json``, as its algorithm's config class."""
    fields = json.loads(Path(path).read_text())
    fields["hidden_sizes"] = tuple(fields["hidden_sizes"])
    config_class = algorithm(fields["algo"]).config_class()
    return config_class(**fields)


def write_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """``torch.save`` to ``path`` atomically."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The checkpoint at ``path`` (it holds numpy and RNG states, so not weights-only)."""
    return torch.load(path, weights_only=False)


def truncate_metrics(run_dir: Path, iteration: int) -> None:
    """Drop the rows of ``metrics.csv`` after ``iteration`` (and any row cut short)."""
    path = run_dir / "metrics.csv"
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
        and int(r["iteration"]) <= iteration
    ]
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fieldnames)
        writer.writeheader()
        writer.writerows(kept)
    os.replace(tmp, path)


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
        c = load_config(config_path)
        title = f"{task_label(c)}, {c.algo}, seed {c.seed}, {c.total_steps:,} steps"
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = run_dir / "learning_curve.png"
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
