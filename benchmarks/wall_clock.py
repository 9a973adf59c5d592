"""Wall-clock per env step of each algorithm on each task, measured interleaved (paper Fig. 3b).

The sweep's own wall-clock figures (``wall_clock_s`` in ``summary.csv``) are not comparable
across algorithms: its runs share the cores with each other and with other work, in changing
proportions. This script times whole training iterations (``Trainer.collect`` +
``Trainer.update``, what ``Trainer.train`` runs without logging, checkpoints or evaluation)
of every algorithm in one process, the algorithms taking turns for ``--rounds`` rounds, and
reports the median of all rounds but the first (a warm-up). Every algorithm runs its preset
(``tuned`` by default) at its own batch size, so the figures are per env step.

With ``--summary`` (a sweep's ``summary.csv``), it also prints each algorithm's final
evaluation return on the task and both ratios to the reference algorithm (the first of
``--algos``). ``--plot`` draws the paper's Fig. 3b: per task, the reference's time per env step
over ``--versus``'s (HATRPO by default) against its final return over ``--versus``'s; points
left of 1 are faster, points above 1 reach more.

    PYTHONPATH=packages/mamujoco_pz/src:packages/acppo/src python benchmarks/wall_clock.py \\
        --tasks HalfCheetah-6x1 Walker2d-2x3 --summary docs/results/mujoco/summary.csv \\
        --csv docs/results/wall_clock.csv --plot docs/results/wall_clock.png
    ... --algos acppo-ps hatrpo        # only these (the first is the reference)
    ... --from-csv                     # only redraw the plot and table from --csv (with
                                       # --summary: the returns joined afresh from it)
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
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import update_scaling  # benchmarks/update_scaling.py, beside this script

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
        raise SystemExit(f"task {task!r}: expected <scenario>-<agent_conf>, e.g. HalfCheetah-6x1")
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
    from acppo.registry import preset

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
        print(f"  {task}: round {r + 1}/{rounds} done", flush=True)
    return {a: (statistics.median(times[a][1:] or times[a]), trainers[a].batch_size) for a in algos}


def task_rows(task: str, timed: dict, preset_name: str, returns: dict[str, float]) -> list[Row]:
    """The table rows of one task; ratios are to the first algorithm of ``timed``."""
    ref = next(iter(timed))
    ref_per_step = timed[ref][0] / timed[ref][1]
    ref_ret = returns.get(ref)
    rows = []
    for algo, (seconds, batch) in timed.items():
        per_step = seconds / batch
        ret = returns.get(algo, "")
        rows.append(
            Row(
                task,
                algo,
                preset_name,
                batch,
                seconds,
                1 / per_step,
                per_step / ref_per_step,
                per_step * 1e6 / 60,
                ret,
                ret / ref_ret if ret != "" and ref_ret else "",
            )
        )
    return rows


def join_returns(rows: list[Row], summary: Path) -> list[Row]:
    """``rows`` with their returns (and ratios) taken afresh from ``summary``."""
    out = []
    for task in dict.fromkeys(r.task for r in rows):
        mine = [r for r in rows if r.task == task]
        timed = {r.algo: (r.s_per_iteration, r.batch) for r in mine}
        out += task_rows(task, timed, mine[0].preset, final_returns(summary, task, mine[0].preset))
    return out


def print_rows(rows: list[Row]) -> None:
    ref = rows[0].algo
    with_returns = any(r.eval_return != "" for r in rows)
    headers = ["task", "algorithm", "s/iteration", "env steps/s", f"time vs {ref}"]
    headers += ["min per 1M steps"] + (["eval return", f"return vs {ref}"] if with_returns else [])
    table = []
    for row in rows:
        cells = [
            row.task,
            row.algo,
            f"{row.s_per_iteration:.3f}",
            f"{row.env_steps_per_s:.0f}",
            f"{row.time_vs_reference:.2f}x",
            f"{row.minutes_per_1m_steps:.1f}",
        ]
        if with_returns:
            cells += [
                f"{row.eval_return:.0f}" if row.eval_return != "" else "n/a",
                f"{row.return_vs_reference:.2f}x" if row.return_vs_reference != "" else "n/a",
            ]
        table.append(cells)
    update_scaling.print_table(headers, table)


def read_rows(path: Path) -> list[Row]:
    """Rows written by ``--csv`` (numbers back as floats, empty cells as "")."""
    types = {f.name: f.type for f in fields(Row)}
    rows = []
    with path.open(newline="") as f:
        for raw in csv.DictReader(f):
            values = {}
            for name, text in raw.items():
                if types[name] == "str" or text == "":
                    values[name] = text
                else:
                    values[name] = int(text) if types[name] == "int" else float(text)
            rows.append(Row(**values))
    return rows


def efficiency_points(rows: list[Row], versus: str) -> list[tuple[str, float, float]]:
    """Per task: (task, reference time / versus time, reference return / versus return), for the
    tasks where both have a final return (the paper's Fig. 3b, HATRPO as the denominator)."""
    points = []
    for task in dict.fromkeys(r.task for r in rows):
        mine = {r.algo: r for r in rows if r.task == task}
        ref, other = next(iter(mine.values())), mine.get(versus)
        if other is None or "" in (ref.eval_return, other.eval_return) or not other.eval_return:
            continue
        points.append(
            (
                task,
                1 / other.time_vs_reference,
                ref.eval_return / other.eval_return,
            )
        )
    return points


def plot(rows: list[Row], versus: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = efficiency_points(rows, versus)
    if not points:
        print(f"no plot: no task has final returns for both {rows[0].algo} and {versus}")
        return
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.axhline(1, color="grey", lw=0.8)
    ax.axvline(1, color="grey", lw=0.8)
    for task, time_ratio, return_ratio in points:
        ax.scatter([time_ratio], [return_ratio], s=40)
        ax.annotate(task, (time_ratio, return_ratio), textcoords="offset points", xytext=(5, 5))
    xs = [p[1] for p in points] + [1.0]
    ys = [p[2] for p in points] + [1.0]
    pad = 0.15
    ax.set_xlim(min(xs) - pad, max(xs) + pad)
    ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ref = rows[0].algo
    ax.set_xlabel(f"time per env step, {ref} / {versus}")
    ax.set_ylabel(f"final eval return, {ref} / {versus}")
    ax.set_title(f"{ref} relative to {versus} ({rows[0].preset} presets)", fontsize=9)
    ax.grid(alpha=0.3)
    update_scaling.save_figure(fig, path)


def main(argv: list[str] | None = None) -> list[Row]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=["HalfCheetah-6x1"], help="e.g. Ant-4x2")
    parser.add_argument(
        "--algos", nargs="+", default=list(ALGOS), help="the first is the reference"
    )
    parser.add_argument("--versus", default="hatrpo", help="the plot's denominator (hatrpo)")
    parser.add_argument("--preset", default="tuned", choices=("tuned", "paper"))
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (first: warm-up)")
    parser.add_argument("--summary", type=Path, default=None, help="a sweep's summary.csv")
    parser.add_argument("--csv", type=Path, default=None, help="also write the table as CSV")
    parser.add_argument("--plot", type=Path, default=None, help="write the Fig. 3b plot (PNG)")
    parser.add_argument(
        "--from-csv", action="store_true", help="only redraw from --csv (times nothing)"
    )
    parser.add_argument("--quick", action="store_true", help="smoke run (figures not comparable)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    if args.from_csv:
        if args.csv is None or not args.csv.is_file():
            parser.error(f"--from-csv needs --csv pointing to an existing file, got {args.csv}")
        rows = read_rows(args.csv)
        if args.summary:  # returns of a later summary beside the timings measured before
            rows = join_returns(rows, args.summary)
    else:
        if len(set(args.algos)) != len(args.algos):
            parser.error(f"--algos has duplicates: {args.algos}")
        for task in args.tasks:
            split_task(task)  # fail on a bad name before any timing
        rounds = 2 if args.quick else args.rounds
        print(f"{args.preset} presets, {rounds} rounds; load {update_scaling.load_average()}")
        rows = []
        for task in args.tasks:
            returns = final_returns(args.summary, task, args.preset) if args.summary else {}
            timed = measure(task, args.algos, args.preset, rounds, args.quick)
            rows += task_rows(task, timed, args.preset, returns)
        print(f"load {update_scaling.load_average()}")
        if args.csv:
            args.csv.parent.mkdir(parents=True, exist_ok=True)
            with args.csv.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=[f.name for f in fields(Row)])
                writer.writeheader()
                writer.writerows(asdict(r) for r in rows)
            print(f"wrote {args.csv}")
    print_rows(rows)
    if args.plot:
        plot(rows, args.versus, args.plot)
    return rows


if __name__ == "__main__":
    main()
