"""Training throughput of two source trees, interleaved: this tree's trainer against another
commit's, on the same machine at the same moments.

The machine's speed drifts by up to 1.5x within a minute, so timing one tree and then the
other can pair a fast moment with a slow one. This script starts one worker process per tree
(``PYTHONPATH`` pointing at that tree's ``packages/*/src``), both holding a ready trainer of
the same config, and alternates short blocks between them for ``--rounds`` rounds (the order
flipped every round). Each round gives one ratio per measure, old time / new time; the median
and the range over rounds are printed.

Measures, per round: ``--collects`` calls of ``Trainer.collect`` and ``--iterations`` whole
iterations (``Trainer.collect`` + ``Trainer.update``, what ``Trainer.train`` runs without
logging, checkpoints or evaluation).

    git worktree add /tmp/old 4dc68fe
    PYTHONPATH=packages/mamujoco_pz/src:packages/acppo/src \\
        python benchmarks/compare_trees.py --old /tmp/old --rounds 12

The config is ACPPO-PS's ``tuned`` preset on HalfCheetah 6x1 (8 envs x 250 steps); ``--algo``
and ``--set field=value`` change it (the same in both trees). Figures are printed, never
asserted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _worker(algo: str, overrides: list[str]) -> None:
    """Worker mode: read ``collect N`` / ``iterate N`` lines, answer with the seconds taken."""
    sys.path.insert(0, str(HERE))
    import update_scaling  # this tree's benchmarks dir; the acppo it imports is PYTHONPATH's
    from acppo.registry import preset

    cfg = preset("tuned", env="HalfCheetah", agent_conf="6x1", algo=algo, progress=False)
    for item in overrides:
        key, value = item.split("=", 1)
        current = getattr(cfg, key)
        setattr(cfg, key, type(current)(value) if current is not None else value)
    cfg.total_steps = 10**9
    trainer = update_scaling.ready_trainer(cfg)
    trainer.update(trainer.collect()[0])  # warm-up
    print("ready", flush=True)
    for line in sys.stdin:
        what, count = line.split()
        t0 = time.perf_counter()
        for _ in range(int(count)):
            if what == "collect":
                trainer.collect()
            else:
                trainer.update(trainer.collect()[0])
        print(time.perf_counter() - t0, flush=True)


class _Tree:
    def __init__(self, root: Path, algo: str, overrides: list[str]) -> None:
        src = [str(root / "packages" / p / "src") for p in ("mamujoco_pz", "acppo")]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(src)}
        cmd = [sys.executable, __file__, "--worker", "--algo", algo]
        for item in overrides:
            cmd += ["--set", item]
        self.proc = subprocess.Popen(
            cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the worker for {root} did not start")

    def run(self, what: str, count: int) -> float:
        self.proc.stdin.write(f"{what} {count}\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _spread(xs: list[float]) -> str:
    return f"median {statistics.median(xs):.2f} (range {min(xs):.2f}-{max(xs):.2f})"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old", type=Path, help="the other tree (a worktree of the old commit)")
    parser.add_argument("--new", type=Path, default=HERE.parent, help="default: this tree")
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--collects", type=int, default=4, help="collects per block")
    parser.add_argument("--iterations", type=int, default=3, help="iterations per block")
    parser.add_argument("--algo", default="acppo-ps")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        _worker(args.algo, args.set)
        return
    if args.old is None:
        parser.error("--old is required")
    print(f"old: {args.old}\nnew: {args.new}\nload average at start {os.getloadavg()[0]:.2f}")
    old, new = _Tree(args.old, args.algo, args.set), _Tree(args.new, args.algo, args.set)
    ratios: dict[str, list[float]] = {"collect": [], "iterate": []}
    count = {"collect": args.collects, "iterate": args.iterations}
    try:
        for r in range(args.rounds):
            pair = (old, new) if r % 2 == 0 else (new, old)
            for what in ratios:
                times = {id(t): t.run(what, count[what]) for t in pair}
                ratios[what].append(times[id(old)] / times[id(new)])
            print(
                f"round {r + 1}: collect new/old {ratios['collect'][-1]:.2f}, "
                f"whole iterations new/old {ratios['iterate'][-1]:.2f}",
                flush=True,
            )
    finally:
        old.close()
        new.close()
    print(f"collect, speed new / old: {_spread(ratios['collect'])}")
    print(f"whole iterations, speed new / old: {_spread(ratios['iterate'])}")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
