"""The main job: train ACPPO (or a baseline) on a Multi-Agent MuJoCo task.

    python examples/train_acppo.py                      # ACPPO-PS, tuned preset, HalfCheetah 6x1
    python examples/train_acppo.py --preset paper --algo acppo-d --env Ant --agent-conf 4x2
    python examples/train_acppo.py --algo mappo         # ippo, mappo, happo, hatrpo, maddpg
    python examples/train_acppo.py --env matrix_game --total-steps 200000
    python examples/train_acppo.py --resume runs/<run>   # continue an interrupted run
    python examples/train_acppo.py --help               # every field, with its docstring
    python examples/train_acppo.py --algo hatrpo --help # the fields of another algorithm

Outputs (config, metrics CSV, TensorBoard events, checkpoints, learning curve, evaluation) go to
``runs/<env>__<algo>__<seed>__<time>/``.
"""

from __future__ import annotations

import argparse
import json
import sys

import tyro

from acppo.registry import ALGORITHMS, preset
from acppo.trainer import Trainer

# A budget that finishes in minutes on 2 cores (override with --total-steps).
DEFAULT_TOTAL_STEPS = 3_000_000


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    front = argparse.ArgumentParser(add_help=False)
    front.add_argument("--preset", choices=["tuned", "paper"], default="tuned")
    front.add_argument("--resume", metavar="RUN_DIR", default=None)
    # Read --algo and --env here too: the algorithm picks the config class, and the tuned preset
    # has per-task defaults (acppo.config.TASK_DEFAULTS).
    front.add_argument("--algo", default="acppo-ps")
    front.add_argument("--env", default=None)
    known, rest = front.parse_known_args(argv)
    if known.resume:
        trainer = Trainer.resume(known.resume)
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
    result = trainer.train()
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
