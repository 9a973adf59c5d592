"""Environment throughput: steps/s of raw MuJoCo, Gymnasium v5, mamujoco_v1 and mamujoco_pz.

Method (both sections): the columns of a task run in one process, interleaved: 10-15 rounds, each
running a short block of every column, in a rotating order. Every ratio (ours against raw
physics, ours against mamujoco_v1) is computed *within* a round, one value per round, and the
median and the range (min-max) of those per-round ratios are reported; steps/s are medians over
the rounds. On a shared, noisy machine a slow drift or a burst of other load then hits both
sides of a ratio alike, and the range shows how much a figure can be trusted.

Single-env tables: every column steps the same robot. Actions are pre-generated (zeros or uniform
in the ctrlrange) and pre-split into per-agent dicts, so neither the RNG nor the action
conversion is timed; episodes auto-reset when they end. ``--clock cpu`` times the single-env
blocks with the calling thread's CPU time (``time.thread_time``) instead of the wall clock, which
leaves out the time other processes take the core (every column runs on the calling thread).

Vector section: env steps/s (copies x step calls per second, wall clock) of
``MaMuJoCoVectorEnv`` for N copies on T threads, next to raw single-thread physics, one
mamujoco_v1 env and mamujoco_v1 through SuperSuit's ``concat_vec_envs_v1``, with a time budget per
cell, printed as a table and plotted (``docs/img/env_throughput.png``).

    PYTHONPATH=packages/mamujoco_pz/src python benchmarks/env_throughput.py --tasks HalfCheetah

See benchmarks/README.md for the options and what each column means.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

TIME_LIMIT = 1000  # the v5 time limit, also used by the raw column


@dataclass(frozen=True)
class Task:
    """One benchmarked task."""

    name: str  # our scenario name, also the table label
    conf: str
    gym_id: str
    ref_scenario: str  # Gymnasium-Robotics' name
    rne: bool  # Gymnasium's env reads cfrc_ext, so mj_rnePostConstraint is part of "raw"
    healthy_z: tuple[float, float] | None = None  # v5 default termination range of torso z
    one_agent_per_joint: bool = False  # the reference needs a custom factorization for conf


TASKS = (
    Task("HalfCheetah", "6x1", "HalfCheetah-v5", "HalfCheetah", rne=False),
    Task("Ant", "4x2", "Ant-v5", "Ant", rne=True, healthy_z=(0.2, 1.0)),
    Task(
        "Humanoid",
        "17x1",
        "Humanoid-v5",
        "Humanoid",
        rne=True,
        healthy_z=(1.0, 2.0),
        one_agent_per_joint=True,
    ),
    Task("ManyAgentSwimmer", "10x2", "Swimmer-v5", "ManySegmentSwimmer", rne=False),
)
COLUMNS = ("raw", "gymnasium", "mamujoco_v1", "ours")


@dataclass
class Column:
    """A ready-to-run env: ``prepare`` converts global actions ``[steps, nu]`` outside the timing,
    ``loop`` steps once per prepared action (resetting at episode ends)."""

    nu: int
    ctrlrange: np.ndarray
    prepare: Callable[[np.ndarray], Sequence[Any]]
    loop: Callable[[Sequence[Any]], None]


# -- the four columns -----------------------------------------------------------------------------


def _reference_env(task: Task) -> Any:
    """mamujoco_v1's ParallelEnv for the task (Humanoid 17x1 through a custom factorization)."""
    from gymnasium_robotics import mamujoco_v1
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

    if not task.one_agent_per_joint:
        return mamujoco_v1.parallel_env(task.ref_scenario, task.conf)
    # With agent_conf=None the reference forces a single agent, so conf stays "17x1".
    parts, edges, globals_ = get_parts_and_edges(task.ref_scenario, None)
    factorization = {"partition": [(n,) for n in parts[0]], "edges": edges, "globals": globals_}
    return mamujoco_v1.parallel_env(task.ref_scenario, task.conf, agent_factorization=factorization)


def _gymnasium_env(task: Task) -> Any:
    """The v5 env as ``gymnasium.make`` returns it (with its wrappers)."""
    if task.ref_scenario.startswith("ManySegment"):
        return _reference_env(task).single_agent_env  # Swimmer-v5 with the generated xml
    import gymnasium

    return gymnasium.make(task.gym_id)


def raw_column(task: Task) -> Column:
    """``mj_step(nstep=frame_skip)`` (+ ``mj_rnePostConstraint``) on the Gymnasium env's model.

    Episodes end where v5's do (torso height out of range, or the time limit), so that raw
    visits the same kind of states as the envs (a fallen Humanoid is slower to simulate); a
    reset is ``mj_resetData`` + ``mj_forward`` without noise.
    """
    env = _gymnasium_env(task).unwrapped
    model, frame_skip = env.model, env.frame_skip
    data = mujoco.MjData(model)
    low, high = task.healthy_z or (-np.inf, np.inf)
    steps = 0

    def loop(actions: Sequence[np.ndarray]) -> None:
        nonlocal steps
        for a in actions:
            data.ctrl[:] = a
            mujoco.mj_step(model, data, nstep=frame_skip)
            if task.rne:
                mujoco.mj_rnePostConstraint(model, data)
            steps += 1
            if steps >= TIME_LIMIT or not low <= data.qpos[2] <= high:
                steps = 0
                mujoco.mj_resetData(model, data)
                mujoco.mj_forward(model, data)

    return Column(model.nu, model.actuator_ctrlrange, list, loop)


def gymnasium_column(task: Task) -> Column:
    env = _gymnasium_env(task)
    env.reset(seed=0)
    model = env.unwrapped.model

    def loop(actions: Sequence[np.ndarray]) -> None:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()

    return Column(model.nu, model.actuator_ctrlrange, list, loop)


def _parallel_column(env: Any, model: mujoco.MjModel) -> Column:
    """A PettingZoo ParallelEnv column; actions are pre-split with the env's own mapping."""
    env.reset(seed=0)

    def prepare(actions: np.ndarray) -> list[dict[str, np.ndarray]]:
        return [env.map_global_action_to_local_actions(a) for a in actions]

    def loop(actions: Sequence[dict[str, np.ndarray]]) -> None:
        for a in actions:
            env.step(a)
            if not env.agents:
                env.reset()

    return Column(model.nu, model.actuator_ctrlrange, prepare, loop)


def mamujoco_v1_column(task: Task) -> Column:
    env = _reference_env(task)
    return _parallel_column(env, env.single_agent_env.unwrapped.model)


def _ours(make: Callable[..., Any], task: Task, **kwargs: Any) -> Any:
    """``make(scenario, conf, **kwargs)``, with a one-joint-per-agent factorization if needed."""
    from mamujoco_pz.robots import get_robot

    try:
        return make(task.name, task.conf, **kwargs)
    except ValueError:
        if not task.one_agent_per_joint:
            raise
        joints = get_robot(task.name, task.conf).joints
        factorization = {"partition": [[j.label] for j in joints]}
        return make(task.name, task.conf, agent_factorization=factorization, **kwargs)


def ours_column(task: Task) -> Column:
    from mamujoco_pz import parallel_env

    env = _ours(parallel_env, task)
    return _parallel_column(env, env.model)


MAKERS = {
    "raw": raw_column,
    "gymnasium": gymnasium_column,
    "mamujoco_v1": mamujoco_v1_column,
    "ours": ours_column,
}


# -- measurement ----------------------------------------------------------------------------------


def _actions(nu: int, ctrlrange: np.ndarray, kind: str, steps: int, seed: int) -> np.ndarray:
    if kind == "zero":
        return np.zeros((steps, nu), dtype=np.float32)
    low, high = ctrlrange.T
    return np.random.default_rng(seed).uniform(low, high, (steps, nu)).astype(np.float32)


def measure(
    columns: dict[str, Column],
    kind: str,
    steps: int,
    rounds: int,
    warmup: int,
    clock: Callable[[], float] = time.perf_counter,
) -> dict[str, list[float]]:
    """Steps/s of every column in each of ``rounds`` interleaved rounds of ``steps`` steps."""
    some = next(iter(columns.values()))
    actions = _actions(some.nu, some.ctrlrange, kind, steps, seed=0)
    prepared = {name: col.prepare(actions) for name, col in columns.items()}
    for name, col in columns.items():
        col.loop(prepared[name][:warmup])
    names = list(columns)
    rates: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            start = clock()
            columns[name].loop(prepared[name])
            rates[name].append(steps / (clock() - start))
    return rates


def spread(values: Sequence[float | None]) -> tuple[float | None, float | None, float | None]:
    """``(median, min, max)`` of the per-round values (None if a round has none)."""
    if not values or any(v is None for v in values):
        return None, None, None
    return statistics.median(values), min(values), max(values)


def _overhead_us(rate: float | None, raw: float | None) -> float | None:
    """Microseconds per step above raw physics."""
    return None if rate is None or raw is None else 1e6 * (1.0 / rate - 1.0 / raw)


def _ratio(a: float | None, b: float | None) -> float | None:
    """``a / b``, or None when either is missing or ``b`` is not positive (noise)."""
    return None if a is None or b is None or b <= 0 else a / b


# -- the vector section ---------------------------------------------------------------------------

VECTOR_COPIES = (1, 8, 64, 256)
VECTOR_THREADS = (1, 2)
SUPERSUIT_COPIES = (8, 64)
TARGET_AT = (64, 2)  # (copies, threads) where the targets below are read
TARGETS = {  # task: (min x raw single-thread, min x mamujoco_v1), reported, never enforced
    "HalfCheetah": (1.8, 6.5),
    "Ant": (1.3, None),
    "Humanoid": (1.3, None),
}
_POOL_BYTES = 4 << 20  # pre-generated actions per cell, cycled through


@dataclass
class Cell:
    """One vector-section measurement: ``run(k)`` makes ``k`` step calls of ``copies`` envs each,
    cycling through pre-generated random actions (auto-resetting at episode ends)."""

    env: str  # "raw", "mamujoco_v1", "supersuit" or "ours"
    copies: int
    threads: int
    run: Callable[[int], None]


def _pool_size(bytes_per_call: int) -> int:
    return int(np.clip(_POOL_BYTES // bytes_per_call, 16, 1000))


def _cycled(
    loop: Callable[[Sequence[Any]], None], prepared: Sequence[Any]
) -> Callable[[int], None]:
    """``run(k)``: ``loop`` over the next ``k`` prepared actions, wrapping around the pool."""
    pos = 0

    def run(k: int) -> None:
        nonlocal pos
        while k > 0:
            take = min(k, len(prepared) - pos)
            loop(prepared[pos : pos + take])
            pos = (pos + take) % len(prepared)
            k -= take

    return run


def _cycled_batches(step: Callable[[Any], Any], pool: np.ndarray) -> Callable[[int], None]:
    """``run(k)``: ``step`` once per batch of actions, the next ``k`` of the pool."""
    pos = 0

    def run(k: int) -> None:
        nonlocal pos
        for _ in range(k):
            step(pool[pos])
            pos = (pos + 1) % len(pool)

    return run


def single_cell(task: Task, name: str) -> Cell:
    """A single-env column (``raw`` or ``mamujoco_v1``) as a cell of one copy."""
    col = MAKERS[name](task)
    actions = _actions(col.nu, col.ctrlrange, "random", _pool_size(8 * col.nu), seed=1)
    return Cell(name, 1, 1, _cycled(col.loop, col.prepare(actions)))


def supersuit_cell(task: Task, copies: int) -> Cell:
    """mamujoco_v1 through SuperSuit: padded as needed, a Markov vector env, ``copies`` concatenated
    in this process. A call steps ``copies`` envs (it takes one action row per agent per copy)."""
    import supersuit as ss

    env = _reference_env(task)
    env.render_mode = None  # SuperSuit's MarkovVectorEnv reads it; mamujoco_v1 lacks it
    agents = env.possible_agents
    if len({env.observation_space(a).shape for a in agents}) > 1:
        env = ss.pad_observations_v0(env)
    if len({env.action_space(a).shape for a in agents}) > 1:
        env = ss.pad_action_space_v0(env)
    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(env), copies, num_cpus=0, base_class="gymnasium"
    )
    vec.reset(seed=0)
    space = vec.action_space
    shape = (vec.num_envs, *space.shape)
    size = _pool_size(8 * int(np.prod(shape)))
    rng = np.random.default_rng(1)
    pool = rng.uniform(space.low, space.high, (size, *shape)).astype(space.dtype)
    return Cell("supersuit", copies, 1, _cycled_batches(vec.step, pool))


def ours_vector_cell(task: Task, copies: int, threads: int) -> Cell:
    """``MaMuJoCoVectorEnv`` stepped with padded ``[copies, n_agents, max_act_dim]`` actions."""
    from mamujoco_pz.vector import MaMuJoCoVectorEnv

    env = _ours(MaMuJoCoVectorEnv, task, num_envs=copies, num_threads=threads)
    env.reset(seed=0)
    low, high = np.zeros(env.act_mask.shape), np.zeros(env.act_mask.shape)
    for i, agent in enumerate(env.possible_agents):
        space = env.action_space(agent)
        low[i, : space.shape[0]], high[i, : space.shape[0]] = space.low, space.high
    size = _pool_size(8 * copies * low.size)
    pool = np.random.default_rng(1).uniform(low, high, (size, copies, *low.shape))
    return Cell("ours", copies, threads, _cycled_batches(env.step, pool))


def vector_cells(
    task: Task, copies: Sequence[int], threads: Sequence[int], ss_copies: Sequence[int]
) -> tuple[dict[str, Cell], list[str]]:
    """Every cell of one task, keyed by label, and the ones that could not be built."""
    makers: dict[str, Callable[[], Cell]] = {
        "raw": lambda: single_cell(task, "raw"),
        "mamujoco_v1": lambda: single_cell(task, "mamujoco_v1"),
    }
    for n in ss_copies:
        makers[f"supersuit N={n}"] = lambda n=n: supersuit_cell(task, n)
    for n in copies:
        for t in threads:
            makers[f"ours N={n} T={t}"] = lambda n=n, t=t: ours_vector_cell(task, n, t)
    cells, skipped = {}, []
    for label, make in makers.items():
        try:
            cells[label] = make()
        except Exception as e:  # a missing package, or a reference that cannot be copied
            skipped.append(f"{label} {task.name} {task.conf}: {type(e).__name__}: {e}")
    return cells, skipped


def measure_cells(cells: dict[str, Cell], budget: float, rounds: int) -> dict[str, list[float]]:
    """Env steps/s (copies x calls / s) of every cell in each of ``rounds`` interleaved rounds,
    each giving every cell ``budget / rounds`` seconds (a cell finishes the call it is in)."""
    slot = budget / rounds
    chunk = {}
    for label, cell in cells.items():
        # Warm-up, which also sizes the calls made between two looks at the clock (~10 ms).
        calls, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < min(0.05, slot / 2) or calls == 0:
            cell.run(1)
            calls += 1
        chunk[label] = max(1, int(0.01 * calls / elapsed))
    labels = list(cells)
    rates: dict[str, list[float]] = {label: [] for label in labels}
    for r in range(rounds):
        for label in labels[r % len(labels) :] + labels[: r % len(labels)]:
            cell, k = cells[label], chunk[label]
            calls, start = 0, time.perf_counter()
            while (elapsed := time.perf_counter() - start) < slot:
                cell.run(k)
                calls += k
            rates[label].append(cell.copies * calls / elapsed)
    return rates


def _round_ratios(
    per_round: dict[str, list[float]], label: str, ref: str
) -> tuple[float | None, float | None, float | None]:
    """Median and range of ``label``'s rate over ``ref``'s, one ratio per round."""
    if ref not in per_round:
        return None, None, None
    return spread([a / b for a, b in zip(per_round[label], per_round[ref], strict=True)])


def run_vector(
    tasks: Sequence[Task],
    copies: Sequence[int],
    ss_copies: Sequence[int],
    budget: float,
    rounds: int,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Measure every task's cells; one record per cell, with its ratios to raw and mamujoco_v1."""
    records, skipped = [], []
    for task in tasks:
        cells, skip = vector_cells(task, copies, VECTOR_THREADS, ss_copies)
        skipped += skip
        per_round = measure_cells(cells, budget, rounds) if cells else {}

        for label, cell in cells.items():
            records.append(
                {
                    "section": "vector",
                    "task": f"{task.name} {task.conf}",
                    "env": cell.env,
                    "copies": cell.copies,
                    "threads": cell.threads,
                    "steps_per_s": statistics.median(per_round[label]),
                    **_spread_fields("x_raw", _round_ratios(per_round, label, "raw")),
                    **_spread_fields(
                        "x_mamujoco_v1", _round_ratios(per_round, label, "mamujoco_v1")
                    ),
                }
            )
        del cells  # free the copies (and their threads) before the next task
    return records, skipped


def target_lines(records: Sequence[dict[str, Any]], tasks: Sequence[Task]) -> list[str]:
    """Whether each target was met, read at ``TARGET_AT`` (never an error)."""
    n, t = TARGET_AT
    lines = []
    for task in tasks:
        if task.name not in TARGETS:
            continue
        label = f"{task.name} {task.conf}"
        rec = next(
            (
                r
                for r in records
                if r["task"] == label
                and r["env"] == "ours"
                and (r["copies"], r["threads"]) == (n, t)
            ),
            None,
        )
        if rec is None:
            lines.append(f"{label}: not measured at N={n}, T={t}")
            continue
        parts = []
        for key, name, goal in zip(
            ("x_raw", "x_mamujoco_v1"), ("raw", "mamujoco_v1"), TARGETS[task.name]
        ):
            if goal is None:
                continue
            value = rec[key]
            verdict = "n/a" if value is None else ("met" if value >= goal else "NOT met")
            parts.append(f"{_fmt_spread(rec, key)}x {name} (target >= {goal}x: {verdict})")
        lines.append(f"{label} at N={n}, T={t}: " + ", ".join(parts))
    return lines


def _series(rows: Sequence[dict[str, Any]], env: str, threads: int = 1) -> list[tuple[int, float]]:
    """``(copies, steps/s)`` of one env at one thread count, by copies."""
    return sorted(
        (r["copies"], r["steps_per_s"]) for r in rows if r["env"] == env and r["threads"] == threads
    )


def plot(records: Sequence[dict[str, Any]], path: Path, subtitle: str) -> None:
    """steps/s vs N per task: ours per thread count, SuperSuit, and reference lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, NullLocator

    tasks = list(dict.fromkeys(r["task"] for r in records))
    ncols = min(2, len(tasks))
    nrows = -(-len(tasks) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(10, 1.4 + 3.6 * nrows), dpi=100, squeeze=False)
    for ax, task in zip(axes.flat, tasks):
        rows = [r for r in records if r["task"] == task]

        top = 0.0
        for threads, marker, color in ((1, "o", "tab:blue"), (2, "s", "tab:orange")):
            pts = _series(rows, "ours", threads)
            if pts:
                ax.plot(
                    *zip(*pts),
                    marker=marker,
                    color=color,
                    lw=2,
                    label=f"mamujoco_pz vector env, T={threads} thread{'s' * (threads > 1)}",
                )
                top = max(top, *(y for _, y in pts))
        pts = _series(rows, "supersuit")
        if pts:
            ax.plot(
                *zip(*pts),
                marker="^",
                color="tab:purple",
                lw=1.5,
                ls="-.",
                label="mamujoco_v1 + SuperSuit concat_vec_envs",
            )
            top = max(top, *(y for _, y in pts))
        for env, scale, style, color, name in (
            ("raw", 1, "-", "black", "raw MuJoCo, 1 thread"),
            ("raw", 2, "--", "black", "2x raw (two-core limit)"),
            ("mamujoco_v1", 1, ":", "tab:red", "mamujoco_v1, 1 env"),
        ):
            pts = _series(rows, env)
            if pts:
                ax.axhline(scale * pts[0][1], ls=style, color=color, lw=1.5, label=name)
                top = max(top, scale * pts[0][1])
        ax.set_xscale("log")
        ticks = sorted({r["copies"] for r in rows})
        ax.set_xticks(ticks, [str(x) for x in ticks])
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_ylim(0, 1.12 * top)
        ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y / 1000:g}k" if y else "0"))
        ax.set_title(task, fontsize=13)
        ax.set_xlabel("copies N (num_envs, log scale)", fontsize=11)
        ax.set_ylabel("env steps/s", fontsize=11)
        ax.tick_params(labelsize=10)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(tasks) :]:
        ax.set_visible(False)
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.legend(
        list(legend.values()), list(legend), loc="lower center", ncol=3, fontsize=10, frameon=False
    )
    fig.suptitle(f"Env throughput: env steps/s vs copies N\n{subtitle}", fontsize=14)
    fig.tight_layout(rect=(0, 0.08 if nrows > 1 else 0.16, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


# -- output ---------------------------------------------------------------------------------------


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def header() -> str:
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    versions = ", ".join(
        f"{p} {_version(p)}" for p in ("mujoco", "numpy", "gymnasium", "gymnasium_robotics")
    )
    return (
        f"machine: {cpu}, nproc {usable} (of {os.cpu_count()})\n"
        f"python {platform.python_version()}, {versions}\n"
        "Timings are noisy: only ratios between columns of one run are meaningful."
    )


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "unknown"


def _busy_seconds() -> float | None:
    """CPU seconds the whole machine has spent busy since boot (Linux), or None."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = ticks[3] + ticks[4]  # idle + iowait
    return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")  # user .. steal


class OtherLoad:
    """How many cores other processes kept busy on average since ``start()``: the machine's busy
    time minus this process's CPU time, over the wall time. A shared machine makes the figures
    low, the T = 2 ones above all, so each section reports it."""

    def start(self) -> None:
        self._t = (time.perf_counter(), _busy_seconds(), self._own())

    @staticmethod
    def _own() -> float:
        t = os.times()
        return t.user + t.system

    def report(self) -> str:
        wall0, busy0, own0 = self._t
        busy = _busy_seconds()
        if busy is None or busy0 is None:
            return "other processes' CPU use: unknown"
        wall = time.perf_counter() - wall0
        others = max(0.0, (busy - busy0) - (self._own() - own0)) / wall
        return f"other processes kept {others:.2f} cores busy on average meanwhile"


def _fmt(value: float | None, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Plain-text table: the two label columns left-aligned, the numbers right-aligned."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]

    def fmt(cells: Sequence[str]) -> str:
        return "  ".join(
            c.ljust(w) if i < 2 else c.rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    line = fmt(headers)
    return "\n".join([line, "-" * len(line), *(fmt(r) for r in rows)])


DEFAULT_PLOT = Path(__file__).resolve().parents[1] / "docs" / "img" / "env_throughput.png"


CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}


def run_single(
    tasks: Sequence[Task], steps: int, rounds: int, warmup: int, clock: str = "wall"
) -> tuple[list[dict[str, Any]], list[str]]:
    """The single-env tables: one record per task and kind of actions, with the ratios
    ours/mamujoco_v1 (rate and overhead over raw) computed per round."""
    records, skipped = [], []
    for task in tasks:
        columns = {}
        for name, make in MAKERS.items():
            try:
                columns[name] = make(task)
            except Exception as e:  # a missing package or a robot not written yet
                skipped.append(f"{name} {task.name} {task.conf}: {type(e).__name__}: {e}")
        if not columns:
            continue
        for kind in ("zero", "random"):
            per_round = measure(columns, kind, steps, rounds, warmup, CLOCKS[clock])
            rounds_of = [
                {c: (per_round[c][r] if c in per_round else None) for c in COLUMNS}
                for r in range(rounds)
            ]
            rate = {c: statistics.median(per_round[c]) if c in per_round else None for c in COLUMNS}
            ovh = {c: _overhead_us(rate[c], rate["raw"]) for c in COLUMNS[1:]}
            rate_ratio = spread([_ratio(x["ours"], x["mamujoco_v1"]) for x in rounds_of])
            ovh_ratio = spread(
                [
                    _ratio(
                        _overhead_us(x["ours"], x["raw"]),
                        _overhead_us(x["mamujoco_v1"], x["raw"]),
                    )
                    for x in rounds_of
                ]
            )
            records.append(
                {
                    "section": "single",
                    "task": f"{task.name} {task.conf}",
                    "actions": kind,
                    **{f"{c}_steps_per_s": rate[c] for c in COLUMNS},
                    **{f"{c}_overhead_us": ovh[c] for c in COLUMNS[1:]},
                    **_spread_fields("ours/v1_rate", rate_ratio),
                    **_spread_fields("ours/v1_overhead", ovh_ratio),
                }
            )
    return records, skipped


def _spread_fields(name: str, values: tuple[float | None, ...]) -> dict[str, float | None]:
    return dict(zip((name, f"{name}_min", f"{name}_max"), values, strict=True))


def _fmt_spread(record: dict[str, Any], name: str) -> str:
    """``median [min-max]`` of a per-round ratio."""
    mid, low, high = record[name], record[f"{name}_min"], record[f"{name}_max"]
    if mid is None:
        return "n/a"
    return f"{mid:.2f} [{low:.2f}-{high:.2f}]"


def print_single(records: Sequence[dict[str, Any]]) -> None:
    rate_headers = ["task", "actions", "raw*", "gymnasium", "mamujoco_v1", "ours", "ours/v1"]
    rate_rows = [
        [r["task"], r["actions"]]
        + [_fmt(r[f"{c}_steps_per_s"], ",.0f") for c in COLUMNS]
        + [_fmt_spread(r, "ours/v1_rate")]
        for r in records
    ]
    ovh_headers = ["task", "actions", "gymnasium", "mamujoco_v1", "ours", "ours/v1"]
    ovh_rows = [
        [r["task"], r["actions"]]
        + [_fmt(r[f"{c}_overhead_us"], ".1f") for c in COLUMNS[1:]]
        + [_fmt_spread(r, "ours/v1_overhead")]
        for r in records
    ]
    print("Throughput, env steps/s, median over the rounds (higher is better);")
    print("ours/v1: the per-round ratio, median [min-max]")
    print(table(rate_headers, rate_rows))
    print(
        "\nOverhead over raw physics, us/step = 1/rate - 1/raw_rate (medians); ours/v1: the"
        "\nper-round ratio of the overheads, median [min-max] (target: <= 0.33)"
    )
    print(table(ovh_headers, ovh_rows))
    print(
        "\n* raw = mujoco.mj_step(model, data, nstep=frame_skip) on the Gymnasium env's model, one"
        "\n  thread, plus mj_rnePostConstraint for Ant and Humanoid (Gymnasium always calls it since"
        "\n  their observation reads cfrc_ext). raw ends episodes where v5 does (torso height"
        f"\n  out of range, {TIME_LIMIT} steps) with mj_resetData + mj_forward, without reset noise."
    )


def print_vector(records: Sequence[dict[str, Any]], tasks: Sequence[Task]) -> None:
    headers = ["task", "env", "N", "T", "steps/s", "x raw", "x mamujoco_v1"]
    rows = [
        [r["task"], r["env"], str(r["copies"]), str(r["threads"])]
        + [
            _fmt(r["steps_per_s"], ",.0f"),
            _fmt_spread(r, "x_raw"),
            _fmt_spread(r, "x_mamujoco_v1"),
        ]
        for r in records
    ]
    print("Vector throughput, env steps/s = copies N x step calls / s, median over the rounds")
    print("(higher is better); x raw, x mamujoco_v1: the per-round ratio, median [min-max]")
    print(table(headers, rows))
    print(
        "\nraw = one copy of raw physics on one thread (as above); mamujoco_v1 = one env;"
        "\nsupersuit = mamujoco_v1 -> pad_observations_v0 / pad_action_space_v0 (where the agents'"
        "\n  sizes differ) -> pettingzoo_env_to_vec_env_v1 -> concat_vec_envs_v1(N, num_cpus=0);"
        "\nours = mamujoco_pz.vector.MaMuJoCoVectorEnv(num_envs=N, num_threads=T)."
    )
    n, t = TARGET_AT
    print(f"\nTargets (ours at N={n}, T={t}; reported, not enforced):")
    for line in target_lines(records, tasks):
        print(f"  {line}")


def _write_csv(path: str, records: Sequence[dict[str, Any]]) -> None:
    """One CSV for both sections (a ``section`` column; cells of the other section empty)."""
    fields = list(dict.fromkeys(k for r in records for k in r))
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(records)


def main(argv: Sequence[str] | None = None) -> None:
    by_name = {t.name: t for t in TASKS}
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=list(by_name), default=list(by_name))
    parser.add_argument("--steps", type=int, default=1000, help="steps per column per round")
    parser.add_argument("--rounds", type=int, default=12, help="interleaved single-env rounds")
    parser.add_argument(
        "--clock",
        choices=list(CLOCKS),
        default="wall",
        help="single-env timer: wall clock, or the calling thread's CPU time (steadier on a "
        "shared machine)",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--vector", action="store_true", help="only the vector section (default: both sections)"
    )
    which.add_argument("--no-vector", action="store_true", help="only the single-env tables")
    parser.add_argument(
        "--budget", type=float, default=3.0, help="seconds per vector cell, all rounds together"
    )
    parser.add_argument("--vector-rounds", type=int, default=12, help="interleaved vector rounds")
    parser.add_argument("--csv", metavar="PATH", help="also write the results as CSV")
    parser.add_argument(
        "--plot",
        metavar="PATH",
        help=f"where the vector plot goes (default {DEFAULT_PLOT.relative_to(DEFAULT_PLOT.parents[2])};"
        " with --quick, no plot unless given)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tiny smoke run (200 steps, 2 rounds; vector N = 1, 8 and 0.1 s per cell)",
    )
    args = parser.parse_args(argv)
    tasks = [by_name[n] for n in args.tasks]
    steps, rounds = (200, 2) if args.quick else (args.steps, args.rounds)
    warmup = max(1, min(steps, 500) // 5)
    if args.quick:
        copies, ss_copies, budget, vrounds = (1, 8), (8,), 0.1, 1
    else:
        copies, ss_copies, budget, vrounds = (
            VECTOR_COPIES,
            SUPERSUIT_COPIES,
            args.budget,
            args.vector_rounds,
        )
    plot_path = Path(args.plot) if args.plot else (None if args.quick else DEFAULT_PLOT)

    print(header())
    print(f"load average (1 min) at start: {_load()}")
    other = OtherLoad()
    records: list[dict[str, Any]] = []
    skipped: list[str] = []
    if not args.vector:
        print(
            f"{steps} steps per column per round, {rounds} interleaved rounds, "
            f"{warmup} warm-up steps, {args.clock} clock\n"
        )
        other.start()
        single, skip = run_single(tasks, steps, rounds, warmup, args.clock)
        records += single
        skipped += skip
        print_single(single)
        print(f"(single-env section: {other.report()})")
    if not args.no_vector:
        print(
            f"\nVector section: {budget:g} s per cell in {vrounds} interleaved round(s);"
            " random actions, pre-generated\n"
        )
        other.start()
        vector, skip = run_vector(tasks, copies, ss_copies, budget, vrounds)
        records += vector
        skipped += skip
        print_vector(vector, tasks)
        print(f"(vector section: {other.report()})")
        if plot_path is not None and vector:
            machine = header().splitlines()[0].removeprefix("machine: ")
            plot(vector, plot_path, f"{machine}; random actions, {budget:g} s per point")
            print(f"wrote {plot_path}")
    for line in skipped:
        print(f"n/a: {line}")
    if args.csv and records:
        _write_csv(args.csv, records)
        print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
