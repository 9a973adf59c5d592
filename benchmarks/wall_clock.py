"""Wall-clock per env step of each algorithm on one task, measured interleaved (paper Fig. 3b).

The sweep's own wall-clock figures (``wall_clock_s`` in ``summary.csv``) are not comparable
across algorithms: its runs share the cores with each other and with other work, in changing
proportions. This script times whole training iterations (``Trainer.collect`` +
``Trainer.update``, what ``Trainer.train`` runs without logging, checkpoints or evaluation)
of every algorithm in one process, the algorithms taking turns for ``--rounds`` rounds, and
reports the median of all rounds but the first (a warm-up). Every algorithm runs its preset
(``tuned`` by default) at its own batch size, so the figures are per env step.

With ``--summary`` (a sweep's ``summary.csv``), it also prints each algorithm's final
evaluation return on the task and both ratios to the reference algorithm: the paper's
time-efficiency comparison is wall-clock *and* return of ACPPO-PS relative to HATRPO.

    PYTHONPATH=packages/mamujoco_pz/src:packages/acppo/src python benchmarks/wall_clock.py \\
        --task Walker2d-2x3 --summary docs/results/mujoco/summary.csv
    ... --algos acppo-ps hatrpo        # only these (the first is the reference)
    ... --csv out.csv                  # also write the table as CSV
    ... --quick                        # smoke run: 2 rounds of small iterations

Timings are printed, never asserted. The 1-minute load average is printed at the start and the
end; a load above the benchmark's own (about 1) means other work shared the cores, which
lowers every column alike but leaves the ratios, measured interleaved, meaningful.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import update_scaling  # benchmarks/update_scaling.py, beside this script
from acppo.config import preset

ALGOS = ("acppo-ps", "acppo-d", "mappo", "happo", "ippo", "hatrpo")


@dataclass
class Row:
    task: str
    algo: str
    preset: str
    batch: int
    s_per_iteration: float
    env_steps_per_s: float
    time_vs_reference: float
    minutes_per_1m_steps: float
    eval_return: float | str = ""
    return_vs_reference: float | str = ""


def split_task(task: str) -> tuple[str, str]:
    """``"Walker2d-2x3"`` -> ``("Walker2d", "2x3")``."""
    scenario, sep, conf = task.rpartition("-")
    if not sep or not scenario or not conf:
        raise SystemExit(f"--task {task!r}: expected <scenario>-<agent_conf>, e.g. HalfCheetah-6x1")
    return scenario, conf


def final_returns(summary: Path, task: str, preset_name: str) -> dict[str, float]:
    """Mean eval return per algorithm of ``task`` from a sweep's summary.csv (no overrides)."""
    with summary.open(newline="") as f:
        return {
            row["algo"]: float(row["eval_mean_return"])
            for row in csv.DictReader(f)
            if row["task"] == task and row["preset"] == preset_name and not row["overrides"]
        }


def measure(task: str, algos: list[str], preset_name: str, rounds: int, quick: bool) -> dict:
    """Median seconds per iteration and batch size per algorithm, interleaved over rounds."""
    scenario, conf = split_task(task)
    small = {"num_envs": 2, "rollout_length": 50} if quick else {}
    trainers = {}
    for algo in algos:
        cfg = preset(
            preset_name,
            algo=algo,
            env=scenario,
            agent_conf=conf,
            total_steps=10**6,
            progress=False,
            **small,
        )
        trainers[algo] = update_scaling.ready_trainer(cfg)
    times: dict[str, list[float]] = {a: [] for a in algos}
    for r in range(rounds):
        # Rotate the order so a drift of the machine within a round hits every algorithm alike.
        for algo in algos[r % len(algos) :] + algos[: r % len(algos)]:
            trainer = trainers[algo]
            t0 = time.perf_counter()
            data, _ = trainer.collect()
            trainer.update(data)
            times[algo].append(time.perf_counter() - t0)
        print(f"  round {r + 1}/{rounds} done", flush=True)
    return {a: (statistics.median(times[a][1:] or times[a]), trainers[a].batch_size) for a in algos}


def main(argv: list[str] | None = None) -> list[Row]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="HalfCheetah-6x1", help="e.g. Walker2d-2x3")
    parser.add_argument(
        "--algos", nargs="+", default=list(ALGOS), help="the first is the reference"
    )
    parser.add_argument("--preset", default="tuned", choices=("tuned", "paper"))
    parser.add_argument("--rounds", type=int, default=4, help="interleaved rounds (first: warm-up)")
    parser.add_argument("--summary", type=Path, default=None, help="a sweep's summary.csv")
    parser.add_argument("--csv", type=Path, default=None, help="also write the table as CSV")
    parser.add_argument("--quick", action="store_true", help="smoke run (figures not comparable)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    rounds = 2 if args.quick else args.rounds
    returns = final_returns(args.summary, args.task, args.preset) if args.summary else {}

    print(
        f"{args.task}, {args.preset} presets, {rounds} rounds; load {update_scaling.load_average()}"
    )
    timed = measure(args.task, args.algos, args.preset, rounds, args.quick)
    ref = args.algos[0]
    ref_per_step = timed[ref][0] / timed[ref][1]
    rows = []
    for algo, (seconds, batch) in timed.items():
        per_step = seconds / batch
        ret = returns.get(algo, "")
        ref_ret = returns.get(ref)
        rows.append(
            Row(
                args.task,
                algo,
                args.preset,
                batch,
                seconds,
                1 / per_step,
                per_step / ref_per_step,
                per_step * 1e6 / 60,
                ret,
                ret / ref_ret if ret != "" and ref_ret else "",
            )
        )
    print(f"load {update_scaling.load_average()}")
    headers = ["algorithm", "s/iteration", "env steps/s", f"time vs {ref}", "min per 1M steps"]
    if returns:
        headers += ["eval return", f"return vs {ref}"]
    table = []
    for row in rows:
        cells = [
            row.algo,
            f"{row.s_per_iteration:.3f}",
            f"{row.env_steps_per_s:.0f}",
            f"{row.time_vs_reference:.2f}x",
            f"{row.minutes_per_1m_steps:.1f}",
        ]
        if returns:
            cells += [
                f"{row.eval_return:.0f}" if row.eval_return != "" else "n/a",
                f"{row.return_vs_reference:.2f}x" if row.return_vs_reference != "" else "n/a",
            ]
        table.append(cells)
    update_scaling.print_table(headers, table)
    if args.csv:
        with args.csv.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
            writer.writeheader()
            writer.writerows(asdict(r) for r in rows)
        print(f"wrote {args.csv}")
    return rows


if __name__ == "__main__":
    main()
