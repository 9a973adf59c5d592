"""Environment throughput: steps/s of raw MuJoCo, Gymnasium v5, mamujoco_v1 and mamujoco_pz.

Every column steps the same robot in one process. The columns are interleaved (a few short
rounds, each running every column once, in a rotating order) and the median round is reported,
so that slow drifts of the machine hit every column alike. Actions are pre-generated (zeros or
uniform in the ctrlrange) and pre-split into per-agent dicts, so neither the RNG nor the action
conversion is timed; episodes auto-reset when they end.

    PYTHONPATH=packages/mamujoco_pz/src python benchmarks/env_throughput.py --tasks HalfCheetah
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


def ours_column(task: Task) -> Column:
    from mamujoco_pz import parallel_env
    from mamujoco_pz.robots import get_robot

    try:
        env = parallel_env(task.name, task.conf)
    except ValueError:
        if not task.one_agent_per_joint:
            raise
        joints = get_robot(task.name, task.conf).joints
        env = parallel_env(task.name, task.conf, {"partition": [[j.label] for j in joints]})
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
    columns: dict[str, Column], kind: str, steps: int, rounds: int, warmup: int
) -> dict[str, float]:
    """Median steps/s over ``rounds`` interleaved rounds of ``steps`` steps per column."""
    some = next(iter(columns.values()))
    actions = _actions(some.nu, some.ctrlrange, kind, steps, seed=0)
    prepared = {name: col.prepare(actions) for name, col in columns.items()}
    for name, col in columns.items():
        col.loop(prepared[name][:warmup])
    names = list(columns)
    rates: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            start = time.perf_counter()
            columns[name].loop(prepared[name])
            rates[name].append(steps / (time.perf_counter() - start))
    return {name: statistics.median(v) for name, v in rates.items()}


def _overhead_us(rate: float | None, raw: float | None) -> float | None:
    return None if rate is None or raw is None else 1e6 * (1.0 / rate - 1.0 / raw)


def _ratio(a: float | None, b: float | None) -> float | None:
    """``a / b``, or None when either is missing or ``b`` is not positive (noise)."""
    return None if a is None or b is None or b <= 0 else a / b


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


def main(argv: Sequence[str] | None = None) -> None:
    by_name = {t.name: t for t in TASKS}
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=list(by_name), default=list(by_name))
    parser.add_argument("--steps", type=int, default=3000, help="steps per column per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--csv", metavar="PATH", help="also write the results as CSV")
    parser.add_argument("--quick", action="store_true", help="tiny smoke run (200 steps, 2 rounds)")
    args = parser.parse_args(argv)
    steps, rounds = (200, 2) if args.quick else (args.steps, args.rounds)
    warmup = max(1, min(steps, 500) // 5)

    print(header())
    print(
        f"{steps} steps per round, median of {rounds} interleaved rounds, {warmup} warm-up steps\n"
    )
    records, skipped = [], []
    for task in (by_name[n] for n in args.tasks):
        columns = {}
        for name, make in MAKERS.items():
            try:
                columns[name] = make(task)
            except Exception as e:  # a missing package or a robot not written yet
                skipped.append(f"{name} {task.name} {task.conf}: {type(e).__name__}: {e}")
        if not columns:
            continue
        for kind in ("zero", "random"):
            rate = dict.fromkeys(COLUMNS) | measure(columns, kind, steps, rounds, warmup)
            ovh = {c: _overhead_us(rate[c], rate["raw"]) for c in COLUMNS[1:]}
            records.append(
                {
                    "task": f"{task.name} {task.conf}",
                    "actions": kind,
                    **{f"{c}_steps_per_s": rate[c] for c in COLUMNS},
                    **{f"{c}_overhead_us": ovh[c] for c in COLUMNS[1:]},
                    "ours/v1_rate": _ratio(rate["ours"], rate["mamujoco_v1"]),
                    "ours/v1_overhead": _ratio(ovh["ours"], ovh["mamujoco_v1"]),
                }
            )

    rate_headers = ["task", "actions", "raw*", "gymnasium", "mamujoco_v1", "ours", "ours/v1"]
    rate_rows = [
        [r["task"], r["actions"]]
        + [_fmt(r[f"{c}_steps_per_s"], ",.0f") for c in COLUMNS]
        + [_fmt(r["ours/v1_rate"], ".2f")]
        for r in records
    ]
    ovh_headers = ["task", "actions", "gymnasium", "mamujoco_v1", "ours", "ours/v1"]
    ovh_rows = [
        [r["task"], r["actions"]]
        + [_fmt(r[f"{c}_overhead_us"], ".1f") for c in COLUMNS[1:]]
        + [_fmt(r["ours/v1_overhead"], ".2f")]
        for r in records
    ]
    print("Throughput, env steps/s (higher is better)")
    print(table(rate_headers, rate_rows))
    print("\nOverhead over raw physics, us/step = 1/rate - 1/raw_rate (target: ours/v1 <= 0.33)")
    print(table(ovh_headers, ovh_rows))
    print(
        "\n* raw = mujoco.mj_step(model, data, nstep=frame_skip) on the Gymnasium env's model, one"
        "\n  thread, plus mj_rnePostConstraint for Ant and Humanoid (Gymnasium always calls it since"
        "\n  their observation reads cfrc_ext). raw ends episodes where v5 does (torso height"
        f"\n  out of range, {TIME_LIMIT} steps) with mj_resetData + mj_forward, without reset noise."
    )
    for line in skipped:
        print(f"n/a: {line}")
    if args.csv and records:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(records[0]))
            writer.writeheader()
            writer.writerows(records)
        print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
