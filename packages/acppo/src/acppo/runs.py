"""A run directory's files: ``config.json``, ``checkpoint.pt``, ``metrics.csv`` (and its
TensorBoard mirror), ``learning_curve.png`` and the ``.lock`` of the process training it.

Writes are atomic (a temp file, then ``os.replace``), so a run killed at any moment leaves the
last complete checkpoint and whole metric rows behind. Reading a run (:func:`read_run`) changes
nothing in it; what is wrong with a run directory is a :class:`RunError` whose message is one
line naming the file.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # not POSIX: runs are not locked
    fcntl = None

import torch

from acppo.config import TrainConfig
from acppo.envs import task_label
from acppo.registry import algorithm

__all__ = [
    "MetricsLogger",
    "RunError",
    "RunLock",
    "check_unchanged",
    "default_run_dir",
    "error_summary",
    "load_config",
    "plot_learning_curve",
    "read_checkpoint",
    "read_run",
    "refuse_earlier_run",
    "truncate_metrics",
    "write_checkpoint",
]


class RunError(ValueError):
    """A run directory that cannot be used as asked (missing, damaged or in use by another
    process); the message is one line that names the file and what is wrong."""


def default_run_dir(cfg: TrainConfig) -> Path:
    """``runs/<task>__<algo>__<seed>__<time>``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    task = task_label(cfg, sep="-").replace(":", "-").replace("|", "_")
    return Path("runs") / f"{task}__{cfg.algo}__{cfg.seed}__{stamp}"


def load_config(path: str | os.PathLike) -> TrainConfig:
    """The config a run saved in ``config.json``, as its algorithm's config class
    (:class:`RunError` naming the file if it is not one)."""
    try:
        fields = json.loads(Path(path).read_text())
        fields["hidden_sizes"] = tuple(fields["hidden_sizes"])
        config_class = algorithm(fields["algo"]).config_class()
        return config_class(**fields)
    except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError) as err:
        raise RunError(f"{path} is not a run's config: {error_summary(err)}") from err


def write_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """``torch.save`` to ``path`` atomically."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The checkpoint at ``path`` (it holds numpy and RNG states, so not weights-only);
    :class:`RunError` naming the file if it is cut short, damaged or not a checkpoint."""
    try:
        state = torch.load(path, weights_only=False)
    except Exception as err:  # torch reports a damaged file as OSError, EOFError, RuntimeError...
        size = path.stat().st_size if path.exists() else 0
        raise RunError(
            f"{path} cannot be read ({size} bytes, {error_summary(err)}): it is truncated or "
            "damaged (disk full, interrupted copy?)"
        ) from err
    missing = [
        k
        for k in ("iteration", "global_step", "model")
        if not isinstance(state, dict) or k not in state
    ]
    if missing:
        raise RunError(f"{path} is not a checkpoint of this trainer (no {missing[0]!r})")
    return state


def read_run(run_dir: str | os.PathLike) -> tuple[TrainConfig, dict[str, Any], tuple]:
    """``(config, checkpoint, stamp)`` of the run in ``run_dir``, read without changing
    anything; ``stamp`` identifies the checkpoint file read (see :func:`check_unchanged`).
    :class:`RunError` if the directory, its config or its checkpoint is missing or unreadable."""
    run_dir = Path(run_dir)
    config_path, ckpt_path = run_dir / "config.json", run_dir / "checkpoint.pt"
    if not run_dir.is_dir():
        what = "is not a directory" if run_dir.exists() else "does not exist"
        raise RunError(f"{run_dir} {what}: no run to read there")
    if not config_path.is_file():
        raise RunError(f"{config_path} does not exist: {run_dir} is not a run directory")
    if not ckpt_path.is_file():
        raise RunError(
            f"{ckpt_path} does not exist: the run stopped before its first checkpoint; "
            "start it again"
        )
    cfg = load_config(config_path)
    stamp = _stamp(ckpt_path)
    return cfg, read_checkpoint(ckpt_path), stamp


def refuse_earlier_run(run_dir: Path) -> None:
    """Raise RunError if ``run_dir`` holds another run's results (``metrics.csv`` or
    ``checkpoint.pt``): a new run there would append to its metrics and replace its checkpoint."""
    found = [name for name in ("checkpoint.pt", "metrics.csv") if (run_dir / name).exists()]
    if found:
        raise RunError(
            f"{run_dir} already holds a run ({', '.join(found)}): resume it with --resume "
            f"{run_dir}, or give a new --run-dir"
        )


def check_unchanged(path: Path, stamp: tuple) -> None:
    """:class:`RunError` if ``path`` is no longer the file :func:`read_run` read (another
    process wrote a checkpoint between that read and taking the :class:`RunLock`)."""
    if not path.exists() or _stamp(path) != stamp:
        raise RunError(f"{path} was rewritten by another process after it was read; resume again")


def _stamp(path: Path) -> tuple:
    st = path.stat()
    return (st.st_ino, st.st_mtime_ns, st.st_size)


def error_summary(err: BaseException) -> str:
    """``"TypeName: first line of the message"``: an exception fit for a one-line error."""
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


class RunLock:
    """One process per run directory: an exclusive ``fcntl.flock`` on ``RUN_DIR/.lock``,
    which holds the PID of the process that has it.

    The OS releases the lock when its process ends, however it ends, so a killed run never
    blocks its own resume. The file stays (deleting a lock file races with the next taker).
    Without ``fcntl`` (not POSIX) nothing is locked.
    """

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / ".lock"
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock, or :class:`RunError` naming the PID that holds it."""
        if fcntl is None or self._fd is not None:
            return
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunError(
                f"{self.run_dir} is in use by another process (PID {holder}): one process per "
                "run directory; wait for it to end or stop it (Ctrl-C checkpoints), then resume"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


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
