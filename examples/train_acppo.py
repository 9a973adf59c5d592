"""The main job: train ACPPO (or a baseline) on a Multi-Agent MuJoCo task.

    python examples/train_acppo.py                      # ACPPO-PS, tuned preset, HalfCheetah 6x1
    python examples/train_acppo.py --preset paper --algo acppo-d --env Ant --agent-conf 4x2
    python examples/train_acppo.py --algo mappo         # ippo, mappo, happo, hatrpo, maddpg
    python examples/train_acppo.py --env matrix_game --total-steps 200000
    python examples/train_acppo.py --resume runs/<run>   # continue an interrupted run
    python examples/train_acppo.py --resume runs/<run> --total-steps 5000000  # a new budget
    python examples/train_acppo.py --help               # every field, with its docstring
    python examples/train_acppo.py --algo hatrpo --help # the fields of another algorithm

Outputs (config, metrics CSV, TensorBoard events, checkpoints, learning curve, evaluation) go to
``runs/<env>__<algo>__<seed>__<time>/``. Ctrl-C (or SIGTERM) stops after the current iteration
with a checkpoint and prints the command that resumes; a second Ctrl-C stops at once. With
``--resume`` only ``--total-steps``, ``--eval-episodes``, ``--video`` and ``--progress`` may be
given; the rest is the run's.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
from pathlib import Path

import tyro

from acppo.registry import ALGORITHMS, preset
from acppo.runs import RunError
from acppo.trainer import RESUME_FIELDS, Trainer

# A budget that finishes in minutes on 2 cores (override with --total-steps).
DEFAULT_TOTAL_STEPS = 3_000_000


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    front = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    front.add_argument("--preset", choices=["tuned", "paper"], default="tuned")
    front.add_argument("--resume", metavar="RUN_DIR", default=None)
    # Read --algo and --env here too: the algorithm picks the config class, and the tuned preset
    # has per-task defaults (acppo.config.TASK_DEFAULTS).
    front.add_argument("--algo", default="acppo-ps")
    front.add_argument("--env", default=None)
    known, rest = front.parse_known_args(argv)
    if known.resume:
        run_dir, changes = resume_arguments(argv)
        try:
            trainer = Trainer.resume(run_dir, **changes)
        except ValueError as err:  # RunError (missing, damaged) or a change not allowed
            sys.exit(f"error: {err}")
    else:
        if known.algo not in ALGORITHMS:
            sys.exit(f"error: unknown algo {known.algo!r}; available: {sorted(ALGORITHMS)}")
        task = {} if known.env is None else {"env": known.env}
        default = preset(known.preset, algo=known.algo, total_steps=DEFAULT_TOTAL_STEPS, **task)
        cfg = tyro.cli(
            type(default),
            default=default,
            args=rest,
            prog="train_acppo.py",
            description=(
                f"{__doc__}\n--preset {{tuned,paper}} (default tuned) picks the defaults; "
                f"--algo {{{','.join(ALGORITHMS)}}} (default acppo-ps) the algorithm."
            ),
        )
        try:
            trainer = Trainer(cfg)  # validates the config and builds the env before any work
        except ValueError as err:
            sys.exit(f"error: {err}")
    print(f"run directory: {trainer.run_dir}")
    resume = shlex.join([_python(), sys.argv[0], "--resume", str(trainer.run_dir)])
    try:
        result = trainer.train(handle_signals=True)
    except RunError as err:  # the run directory is in use by another process
        sys.exit(f"error: {err}")
    except KeyboardInterrupt:
        if trainer.last_checkpoint is None:
            sys.exit("stopped before the first checkpoint: nothing to resume, start the run again")
        print(
            f"stopped at once; the checkpoint of iteration {trainer.last_checkpoint} is intact. "
            f"Resume with: {resume}",
            file=sys.stderr,
        )
        sys.exit(128 + signal.SIGINT)
    if "signal" in result:
        name = result["signal"]
        print(
            f"{name}: stopped after iteration {result['iteration']} of "
            f"{trainer.num_iterations}, checkpoint written. Resume with: {resume}",
            file=sys.stderr,
        )
        sys.exit(128 + signal.Signals[name])
    print(json.dumps(result, indent=2))
    return result


def resume_arguments(argv: list[str]) -> tuple[str, dict]:
    """``--resume RUN_DIR`` and the settings a resume may change (``acppo.trainer.
    RESUME_FIELDS``); exits with a one-line error for any other argument."""
    flags = [f"--{name.replace('_', '-')}" for name in RESUME_FIELDS]
    parser = argparse.ArgumentParser(
        prog="train_acppo.py",
        usage=f"train_acppo.py --resume RUN_DIR [{'] ['.join(flags)}]",
        allow_abbrev=False,
    )
    parser.add_argument("--resume", metavar="RUN_DIR", required=True)
    parser.add_argument("--total-steps", type=int, help="a new budget (at least the steps done)")
    parser.add_argument("--eval-episodes", type=int)
    parser.add_argument("--video", action=argparse.BooleanOptionalAction)
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction)
    parser.error = lambda message: sys.exit(f"error: {message}")  # one line, no usage block
    args, rest = parser.parse_known_args(argv)
    if rest:
        flag = next((a for a in rest if a.startswith("-")), rest[0]).split("=")[0]
        sys.exit(
            f"error: {flag} cannot change on resume (the run's config.json fixes it); "
            f"with --resume only {', '.join(flags)} may be given"
        )
    changes = {k: getattr(args, k) for k in RESUME_FIELDS if getattr(args, k) is not None}
    return args.resume, changes


def _python() -> str:
    """How this interpreter was invoked (``python``), for the command printed to resume."""
    orig = getattr(sys, "orig_argv", None)
    return orig[0] if orig else Path(sys.executable).name


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:  # before training started (building the env, reading the run)
        sys.exit("interrupted")
