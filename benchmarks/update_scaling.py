"""Wall time of one policy update against the number of agents (the paper's §5.4, Fig. 3b).

For ManyAgentSwimmer with 4, 10, 20 and 40 agents (confs ``Nx2``), one batch of the same size
(``num_envs x rollout_length`` samples per agent) is collected per conf with a random-order
ACPPO-PS policy and then given to each algorithm's ``update``: ACPPO-PS, ACPPO-HA, MAPPO, HAPPO and
HATRPO, all from their ``tuned`` presets with the same epochs, so the table isolates how each
update's cost grows with agents. Before an algorithm's updates, the batch's behaviour
log-probabilities and values are recomputed with that algorithm's model (its ratios start at 1
as in training). Each cell is the median of ``--repeats`` updates after a warm-up update.

    PYTHONPATH=packages/mamujoco_pz/src:packages/acppo/src python benchmarks/update_scaling.py
    ... --quick               # smoke run (small batch, 2 epochs; figures not comparable)
    ... --plot docs/img/update_scaling.png --csv out.csv

Prints the update seconds per algorithm and agent count, the cost per agent-sample and its ratio
to the smallest agent count ("worst / smallest": the largest of those ratios, the issue's
"stays within 1.5x" figure; a fixed per-update overhead makes the cost per agent-sample fall as
agents are added, so it can be below 1), and each algorithm's time relative to ACPPO-PS. Timings are printed,
never asserted; the 1-minute load average is printed at the start and the end.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from acppo.registry import preset
from acppo.trainer import Trainer

CONFS = ("4x2", "10x2", "20x2", "40x2")
ALGOS = ("acppo-ps", "acppo-ha", "mappo", "happo", "hatrpo")


@dataclass
class Cell:
    algo: str
    conf: str
    n_agents: int
    samples: int
    ppo_epochs: int
    update_s: float
    us_per_agent_sample: float


def load_average() -> str:
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:  # not available on every platform
        return "n/a"


def ready_trainer(cfg) -> Trainer:
    """A Trainer whose env is reset and ready to ``collect`` (no run directory is written)."""
    trainer = Trainer(cfg, run_dir=os.devnull)  # never written: train() is not called
    trainer.rollout.reset(cfg.seed)
    return trainer


def order(trainer: Trainer) -> torch.Tensor:
    return torch.as_tensor(trainer.order_rng.permutation(trainer.n_agents))


def time_updates(trainer: Trainer, data, repeats: int) -> float:
    """Median seconds of ``repeats`` updates after one warm-up update."""
    model = trainer.model
    with torch.no_grad():
        data.log_probs = model.log_prob_entropy(data.obs, data.actions)[0]
        data.values = model.value(data.obs, data.states)
    model.update(data, order(trainer), trainer.generator)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.update(data, order(trainer), trainer.generator)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(
    confs: tuple[str, ...],
    algos: tuple[str, ...],
    num_envs: int,
    rollout_length: int,
    ppo_epochs: int,
    repeats: int,
    preset_name: str = "tuned",
    critic_epochs: int | None = None,
) -> list[Cell]:
    """Time ``algos``' updates on one shared batch per conf (see the module docstring)."""
    cells: list[Cell] = []
    samples = num_envs * rollout_length
    for conf in confs:
        base = dict(
            env="ManyAgentSwimmer",
            agent_conf=conf,
            num_envs=num_envs,
            rollout_length=rollout_length,
            ppo_epochs=ppo_epochs,
            total_steps=samples,
            progress=False,
            torch_threads=torch.get_num_threads(),
        )
        if critic_epochs is not None:
            base["critic_epochs"] = critic_epochs
        collector = ready_trainer(preset(preset_name, algo="acppo-ps", **base))
        data, _ = collector.collect()
        collector.env.close()
        for algo in algos:
            trainer = Trainer(preset(preset_name, algo=algo, **base), run_dir=os.devnull)
            trainer.env.close()
            seconds = time_updates(trainer, data, repeats)
            n = trainer.n_agents
            cells.append(
                Cell(algo, conf, n, samples, ppo_epochs, seconds, 1e6 * seconds / (samples * n))
            )
            print(f"  {algo:9s} {conf:5s} {seconds:8.2f} s", flush=True)
    return cells


def print_table(headers: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(headers, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |")


def report(cells: list[Cell]) -> None:
    algos = list(dict.fromkeys(c.algo for c in cells))
    confs = list(dict.fromkeys(c.conf for c in cells))
    by = {(c.algo, c.conf): c for c in cells}
    print("\n## update seconds (x ACPPO-PS at the same agent count)")
    print_table(
        ["algo", *[f"{by[(algos[0], k)].n_agents} agents" for k in confs]],
        [
            [
                a,
                *[
                    f"{by[(a, k)].update_s:.2f} ({by[(a, k)].update_s / by[('acppo-ps', k)].update_s:.1f}x)"
                    if ("acppo-ps", k) in by
                    else f"{by[(a, k)].update_s:.2f}"
                    for k in confs
                ],
            ]
            for a in algos
        ],
    )
    print("\n## cost per agent-sample, us (x the smallest agent count)")
    print_table(
        ["algo", *[f"{by[(algos[0], k)].n_agents} agents" for k in confs], "worst / smallest"],
        [
            [
                a,
                *[
                    f"{by[(a, k)].us_per_agent_sample:.2f} "
                    f"({by[(a, k)].us_per_agent_sample / by[(a, confs[0])].us_per_agent_sample:.2f}x)"
                    for k in confs
                ],
                f"{max(by[(a, k)].us_per_agent_sample for k in confs) / by[(a, confs[0])].us_per_agent_sample:.2f}",
            ]
            for a in algos
        ],
    )


def plot(cells: list[Cell], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, ax = plt.subplots(figsize=(6, 4))
    for algo in dict.fromkeys(c.algo for c in cells):
        mine = [c for c in cells if c.algo == algo]
        ax.plot([c.n_agents for c in mine], [c.update_s for c in mine], marker="o", label=algo)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ticks = sorted({c.n_agents for c in cells})
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("agents (ManyAgentSwimmer Nx2)")
    ax.set_ylabel("seconds per policy update")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    save_figure(fig, path)


def save_figure(fig, path: Path, dpi: int = 110) -> None:
    """Write ``fig`` to ``path`` (making its folder), close it and say so."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> list[Cell]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke run (figures not comparable)")
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), help="algorithms to time")
    parser.add_argument("--confs", nargs="+", default=list(CONFS), help="ManyAgentSwimmer confs")
    parser.add_argument("--num-envs", type=int, default=4)
    parser.add_argument("--rollout-length", type=int, default=250)
    parser.add_argument("--ppo-epochs", type=int, default=10, help="(the tuned presets' 10)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--csv", type=Path, default=None, help="also write the cells as CSV")
    parser.add_argument("--plot", type=Path, default=None, help="write the figure (PNG)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.torch_threads)
    if args.quick:
        args.num_envs, args.rollout_length, args.ppo_epochs, args.repeats = 2, 50, 2, 1
    print(
        f"python {platform.python_version()}, torch {torch.__version__}, torch threads "
        f"{torch.get_num_threads()}, cpus {os.cpu_count()}, load average {load_average()}"
    )
    samples = args.num_envs * args.rollout_length
    print(
        f"batch {args.num_envs} x {args.rollout_length} = {samples} samples per agent, "
        f"{args.ppo_epochs} PPO epochs (tuned presets otherwise), median of {args.repeats}"
    )
    cells = measure(
        tuple(args.confs),
        tuple(args.algos),
        args.num_envs,
        args.rollout_length,
        args.ppo_epochs,
        args.repeats,
    )
    report(cells)
    print(f"\nload average at end {load_average()}")
    if args.csv is not None:
        with args.csv.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(Cell.__dataclass_fields__))
            writer.writeheader()
            writer.writerows(asdict(c) for c in cells)
        print(f"wrote {args.csv}")
    if args.plot is not None:
        plot(
            cells,
            args.plot,
            f"one update, {samples} samples per agent, {args.ppo_epochs} epochs "
            f"(tuned presets), {os.cpu_count()} cores",
        )
    return cells


if __name__ == "__main__":
    main()
