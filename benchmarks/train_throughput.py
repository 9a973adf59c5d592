"""Training throughput of the ACPPO trainer: env steps/s with updates, and update cost vs agents.

Section 1 (``train``): ACPPO-PS on HalfCheetah 6x1 with the paper's batch (4 envs x 1000 steps)
and 50 PPO epochs, over a few iterations of ``Trainer.collect`` + ``ACPPO.update`` (the loop of
``Trainer.train`` without logging, checkpoints or evaluation). Prints the collection time, the
update time and env steps/s including updates (batch / (collect + update)). Target: >= 3000 env
steps/s on 2 cores.

Section 2 (``scaling``): the time of one ``ACPPO.update`` on ManyAgentSwimmer with 4, 10, 20 and
40 agents (confs ``Nx2``) at the same per-agent batch, for ACPPO-PS and ACPPO-HA. One batch is
collected per conf (with the PS model) and reused by both algorithms; for HA the behaviour
log-probabilities are recomputed with the HA model so its PPO ratios start at 1 as in training.
Prints the update cost per agent-sample (update seconds / (batch x agents)) and its ratio
between the largest and the smallest agent count. Target: the ratio is within 1.5x.

    PYTHONPATH=packages/mamujoco_pz/src:packages/acppo/src python benchmarks/train_throughput.py
    ... --quick              # smoke run: small batches, few epochs (figures not comparable)
    ... --csv out.csv        # also write every row as CSV
    ... --update-threads 1   # section 1's updates on one torch thread (default: one per core)

Threads. Section 1 runs the trainer's own code path (``Trainer.collect`` and ``Trainer.update``)
with the trainer's thread settings: the rollout networks on ``--torch-threads`` (default 1, the
trainer's default: per-step calls on a few rows are slower on more threads) and the update on
``--update-threads`` (the config field ``update_threads``; default here: one per core, since
the physics is idle during the update). Section 2 runs every update on ``--torch-threads``.
With more threads than free cores (other processes using them), an update can be several
times slower; compare ``--update-threads 1`` when the machine is shared.

Timings are printed, never asserted: a busy machine changes the numbers, not the exit code. The
1-minute load average is printed at the start and the end; a load well above the benchmark's own
(about 2 while it runs) means other work shared the cores and the figures are low.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import torch

import update_scaling  # benchmarks/update_scaling.py, beside this script
from acppo.registry import preset

SPS_TARGET = 3000.0
SCALING_TARGET = 1.5
SWIMMER_CONFS = ("4x2", "10x2", "20x2", "40x2")


@dataclass
class Row:
    """One measured cell (both sections share the CSV layout; unused fields stay empty)."""

    section: str
    task: str
    algo: str
    n_agents: int
    batch: int
    ppo_epochs: int
    critic_epochs: int
    iteration: int | str = ""
    collect_s: float | str = ""
    update_s: float | str = ""
    env_steps_per_s: float | str = ""
    us_per_agent_sample: float | str = ""


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not available on every platform
        return os.cpu_count() or 1


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:  # not available on every platform
        return "n/a"


_trainer = update_scaling.ready_trainer


def bench_train(
    num_envs: int,
    rollout_length: int,
    ppo_epochs: int,
    iterations: int,
    torch_threads: int = 1,
    update_threads: int | None = None,
    num_threads: int = 2,
) -> tuple[list[Row], dict]:
    """Section 1: collect + update iterations of ACPPO-PS on HalfCheetah 6x1."""
    batch = num_envs * rollout_length
    cfg = preset(
        "paper",
        env="HalfCheetah",
        agent_conf="6x1",
        algo="acppo-ps",
        num_envs=num_envs,
        rollout_length=rollout_length,
        ppo_epochs=ppo_epochs,
        total_steps=batch * iterations,
        torch_threads=torch_threads,
        update_threads=update_threads,
        num_threads=num_threads,
        progress=False,
    )
    trainer = _trainer(cfg)
    rows: list[Row] = []
    for it in range(1, iterations + 1):
        t0 = time.perf_counter()
        data, _ = trainer.collect()
        t1 = time.perf_counter()
        trainer.update(data)
        t2 = time.perf_counter()
        rows.append(
            Row(
                "train",
                "HalfCheetah 6x1",
                cfg.algo,
                trainer.n_agents,
                batch,
                cfg.ppo_epochs,
                cfg.critic_epochs,
                iteration=it,
                collect_s=t1 - t0,
                update_s=t2 - t1,
                env_steps_per_s=batch / (t2 - t0),
            )
        )
    collect = sum(r.collect_s for r in rows)
    update = sum(r.update_s for r in rows)
    total = Row(
        "train",
        "HalfCheetah 6x1",
        cfg.algo,
        trainer.n_agents,
        batch,
        cfg.ppo_epochs,
        cfg.critic_epochs,
        iteration="all",
        collect_s=collect,
        update_s=update,
        env_steps_per_s=batch * iterations / (collect + update),
    )
    rows.append(total)
    trainer.env.close()
    return rows, {"sps": total.env_steps_per_s, "collect_sps": batch * iterations / collect}


def bench_scaling(
    confs: tuple[str, ...],
    num_envs: int,
    rollout_length: int,
    ppo_epochs: int,
    critic_epochs: int,
    repeats: int,
) -> list[Row]:
    """Section 2: the time of ``ACPPO.update`` on ManyAgentSwimmer Nx2, PS and HA (the paper
    preset's batch), measured by :func:`update_scaling.measure`."""
    cells = update_scaling.measure(
        confs,
        ("acppo-ps", "acppo-ha"),
        num_envs,
        rollout_length,
        ppo_epochs,
        repeats,
        preset_name="paper",
        critic_epochs=critic_epochs,
    )
    return [
        Row(
            "scaling",
            f"ManyAgentSwimmer {c.conf}",
            c.algo,
            c.n_agents,
            c.samples,
            ppo_epochs,
            critic_epochs,
            update_s=c.update_s,
            us_per_agent_sample=c.us_per_agent_sample,
        )
        for c in sorted(cells, key=lambda c: (c.algo != "acppo-ps", c.n_agents))
    ]


def _print_table(headers: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(headers, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke run (figures not comparable)")
    parser.add_argument("--csv", type=Path, default=None, help="also write every row to this CSV")
    parser.add_argument(
        "--no-train", action="store_true", help="skip section 1 (HalfCheetah steps/s)"
    )
    parser.add_argument(
        "--no-scaling", action="store_true", help="skip section 2 (update cost vs agents)"
    )
    parser.add_argument(
        "--scaling-epochs",
        type=int,
        default=50,
        help="PPO epochs of the section-2 updates (default 50, the paper's)",
    )
    parser.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch threads of the rollout networks and of section 2 (default 1, the trainer's)",
    )
    parser.add_argument(
        "--update-threads",
        type=int,
        default=_cores(),
        help=f"torch threads of section 1's updates (default {_cores()}: one per core)",
    )
    parser.add_argument(
        "--num-threads",
        type=int,
        default=2,
        help="threads stepping section 1's physics (the config's num_threads, default 2)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.torch_threads)

    if args.quick:
        train_kw = dict(num_envs=2, rollout_length=200, ppo_epochs=5, iterations=2)
        scale_kw = dict(num_envs=2, rollout_length=100, ppo_epochs=2, critic_epochs=1, repeats=1)
    else:
        train_kw = dict(num_envs=4, rollout_length=1000, ppo_epochs=50, iterations=2)
        scale_kw = dict(
            num_envs=4,
            rollout_length=1000,
            ppo_epochs=args.scaling_epochs,
            critic_epochs=5,
            repeats=2,
        )

    print(
        f"python {platform.python_version()}, torch {torch.__version__}, "
        f"torch threads {args.torch_threads} (section 1 updates: {args.update_threads}), "
        f"physics threads {args.num_threads}, "
        f"cpus {os.cpu_count()}, "
        f"load average at start {_load()}"
    )
    all_rows: list[Row] = []

    if not args.no_train:
        rows, summary = bench_train(
            **train_kw,
            torch_threads=args.torch_threads,
            update_threads=args.update_threads,
            num_threads=args.num_threads,
        )
        all_rows += rows
        k = train_kw
        print(
            f"\n## ACPPO-PS, HalfCheetah 6x1: {k['num_envs']} envs x {k['rollout_length']} steps, "
            f"{k['ppo_epochs']} PPO epochs, {rows[0].critic_epochs} critic epochs, "
            f"{k['iterations']} iterations"
        )
        _print_table(
            ["iteration", "collect s", "update s", "env steps/s"],
            [
                [
                    str(r.iteration),
                    f"{r.collect_s:.2f}",
                    f"{r.update_s:.2f}",
                    f"{r.env_steps_per_s:.0f}",
                ]
                for r in rows
            ],
        )
        print(f"collection alone: {summary['collect_sps']:.0f} env steps/s")
        met = "met" if summary["sps"] >= SPS_TARGET else "NOT met"
        print(
            f"target >= {SPS_TARGET:.0f} env steps/s including updates: {met} "
            f"({summary['sps']:.0f})"
        )

    if not args.no_scaling:
        rows = bench_scaling(SWIMMER_CONFS, **scale_kw)
        all_rows += rows
        k = scale_kw
        print(
            f"\n## ACPPO.update on ManyAgentSwimmer Nx2: batch {k['num_envs']} x "
            f"{k['rollout_length']} per agent, {k['ppo_epochs']} PPO epochs, "
            f"{k['critic_epochs']} critic epochs, median of {k['repeats']} after a warm-up"
        )
        _print_table(
            ["algo", "conf", "agents", "update s", "us / agent-sample", "x smallest"],
            [
                [
                    r.algo,
                    r.task.split()[-1],
                    str(r.n_agents),
                    f"{r.update_s:.2f}",
                    f"{r.us_per_agent_sample:.2f}",
                    f"{r.us_per_agent_sample / first.us_per_agent_sample:.2f}",
                ]
                for algo in ("acppo-ps", "acppo-ha")
                for first in [next(x for x in rows if x.algo == algo)]
                for r in rows
                if r.algo == algo
            ],
        )
        for algo in ("acppo-ps", "acppo-ha"):
            costs = [r.us_per_agent_sample for r in rows if r.algo == algo]
            ratio = max(costs) / costs[0]  # the worst agent count against the smallest one
            met = "met" if ratio <= SCALING_TARGET else "NOT met"
            print(
                f"{algo}: cost per agent-sample, worst / smallest-count over {rows[0].n_agents}-"
                f"{rows[-1].n_agents} agents = {ratio:.2f} (target <= {SCALING_TARGET}): {met}"
            )

    print(f"\nload average at end {_load()}")
    if args.csv is not None:
        with args.csv.open("w", newline="") as f:
            fields = list(Row.__dataclass_fields__)
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            for r in all_rows:
                writer.writerow(
                    {k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.__dict__.items()}
                )
        print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
