"""Reproduce the paper's experiments: a grid of (task, algorithm, seed, overrides) runs as Ray
tasks, then CSV tables and plots of the finished runs.

    python benchmarks/reproduce.py --experiment matrix --dry-run        # the runs and their status
    python benchmarks/reproduce.py --experiment matrix                  # run what is not finished
    python benchmarks/reproduce.py --experiment mujoco --total-steps 100000 --seeds 1 \\
        --only-algos acppo-ps mappo                                     # a cheaper version
    python benchmarks/reproduce.py --experiment mujoco --ray-address auto   # on a Ray cluster
    python benchmarks/reproduce.py --experiment matrix --summarize      # tables and plots only
    python benchmarks/reproduce.py --root docs/results/matrix --from-csv    # plots from the CSVs
    python benchmarks/reproduce.py --experiment mujoco_acppo --summarize \
        --replace-in docs/results/mujoco --earlier-overrides critic_input=obs  # rows replaced

Experiments (:data:`EXPERIMENTS`, data, not code): ``matrix`` (the continuous matrix game,
ACPPO-PS/-D, MAPPO, HAPPO, 5 seeds, 200k steps), ``mujoco`` (ACPPO-PS/-D, MAPPO, HAPPO, IPPO on
HalfCheetah 6x1, Walker2d 2x3, Ant 4x2 and ManyAgentSwimmer 10x2, 3 seeds, 1M steps; HATRPO on
all four and MADDPG on HalfCheetah 6x1 and Walker2d 2x3, also 3 seeds; one ACPPO-PS run per task
with the ``paper`` preset), ``epochs`` (ACPPO-PS on HalfCheetah 6x1 with 5 to 80 policy epochs) and ``tiny`` (a
few seconds, for the tests). Everything else uses the ``tuned`` preset.

Runs. Each run has its own directory under ``--root`` (default ``runs/reproduce/<experiment>``),
named from the task, algorithm, preset, overrides, budget and seed (no timestamp), e.g.
``HalfCheetah-6x1__acppo-ps__tuned__ppo_epochs=20__1M__s1``. A rerun skips the finished runs
(``eval.json`` present), resumes the interrupted ones from their last checkpoint
(``Trainer.resume``: exactly as if they had not stopped) and starts the others, so a grid can be
completed over several sittings; a checkpoint is written about every ``CHECKPOINT_STEPS`` env
steps. (A task whose env cannot save its state, such as a third-party ParallelEnv whose
instances do not pickle, is restarted instead: ``Trainer.resume`` refuses its checkpoints.) A run directory whose ``config.json`` differs from the grid's config (the grid or a
preset changed) is reported and left alone: delete it, or use another ``--root``. Each Ray task
is one run with ``--num-cpus`` CPUs (default 1: two runs at once on 2 cores), one torch thread
and one physics thread. A failed run is reported (which run, the error) without stopping the
others, and the exit code is 1. Ray starts a local instance unless ``--ray-address`` names a
cluster; the root must then be on a file system that every node sees, and every node needs the
packages installed.

Summary (``--summarize``; also at the end of every sweep), from the finished runs under the
root: ``summary.csv`` (per task x algorithm x preset x overrides x budget: the mean over seeds
of the final evaluation's mean return, its std over seeds, the seed count, the env steps and the
training wall-clock from ``metrics.csv``'s ``time/elapsed``, summed over the sittings of a
resumed run), ``curves.csv`` (mean and std over seeds of ``charts/recent_return`` at every
``global_step`` that all seeds logged with a finite value), one ``<task>.png`` per task and,
with several tasks, ``overview.png`` (one panel per task, one colour per algorithm). The plots and the printed Markdown table are made from the two CSVs only, so ``--from-csv``
redraws them from committed CSVs without the run directories. Stds are population stds
(``ddof=0``, as the trainer's ``eval.json``). A grid that reruns some algorithms of another
(``mujoco_acppo`` of ``mujoco``) puts its rows into the other's committed CSVs with
``--summarize --replace-in docs/results/mujoco --earlier-overrides "critic_input=obs ..."``: the
earlier rows stay beside the new ones, labelled with the overrides that give them back, and
``merged.json`` there lists the rows put in, so merging again (more seeds) replaces them.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import re
import shutil
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CHECKPOINT_STEPS = 50_000
"""A run writes a checkpoint about every this many env steps (``checkpoint_every`` is derived
from it and the run's batch; it changes no result, so it is not compared on resume)."""

SUMMARY_FILE, CURVES_FILE, RUN_FILE = "summary.csv", "curves.csv", "run.json"
MERGED_FILE = "merged.json"  # the rows that --replace-in put into a results directory
SUMMARY_COLUMNS = (
    "task",
    "algo",
    "preset",
    "overrides",
    "total_steps",
    "seeds",
    "seed_list",
    "eval_mean_return",
    "eval_std_return",
    "eval_seed_returns",
    "env_steps",
    "wall_clock_s",
    "wall_clock_std_s",
)
CURVE_COLUMNS = (
    "task",
    "algo",
    "preset",
    "overrides",
    "total_steps",
    "global_step",
    "mean_return",
    "std_return",
    "seeds",
)
# Fields that change no result: not compared between a run directory's config and the grid's.
PRESETS = ("tuned", "paper")
"""The presets a grid can use (``acppo.registry.preset``)."""

IGNORED_FIELDS = ("checkpoint_every", "progress", "run_dir", "worker_timeout_s")


# --------------------------------------------------------------------------------------------
# the grids (data)


@dataclass(frozen=True)
class Grid:
    """Every combination of ``tasks`` x ``algos`` x ``seeds``, with one preset and overrides."""

    tasks: tuple[str, ...]
    """``matrix_game`` or ``<scenario>-<agent_conf>`` (e.g. ``HalfCheetah-6x1``)."""
    algos: tuple[str, ...]
    """Names from ``acppo.registry.ALGORITHMS``."""
    seeds: tuple[int, ...]
    total_steps: int
    """Env steps per run (``--total-steps`` replaces it)."""
    preset: str = "tuned"
    """``tuned`` or ``paper`` (``acppo.registry.preset``)."""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """Config fields set on top of the preset; they are part of the run's name."""


@dataclass(frozen=True)
class Experiment:
    description: str
    grids: tuple[Grid, ...]


MATRIX = ("matrix_game",)
MUJOCO = ("HalfCheetah-6x1", "Walker2d-2x3", "Ant-4x2", "ManyAgentSwimmer-10x2")
MUJOCO_STATE = ("HalfCheetah-6x1", "Walker2d-2x3", "Ant-4x2", "Humanoid-17x1")
FULL_STATE = {"agent_obsk": None}
"""The paper's information setting: every agent observes the full state."""
READINGS: dict[str, dict[str, Any]] = {
    "default": {},
    "network": {"advantage_source": "network"},
    "centred": {"delta_centering": True},
    "centred-agents": {"delta_centering": "agents"},
    "epoch": {"coefficient_every": "epoch"},
    "alpha-one": {"coefficient": "one"},
}
"""ACPPO's readings of eq. 14-21 in the ablation (docs/algorithms/acppo.md), as overrides."""
ABLATION_TASKS = ("HalfCheetah-6x1", "Ant-4x2")
ENTROPY_MATCHED = {"coefficient": "one", "entropy_coef": 0.01 / 1.2}
"""The second control of experiment A: alpha = 1 with the entropy bonus the default reading
effectively has. Under RMSprop a coefficient of 1 + eps = 1.2 on every sample scales only the
surrogate, which is the same as alpha = 1 with the tuned preset's ``entropy_coef`` 0.01 / 1.2;
this control separates that reweighting from what the coefficient tells apart."""

EXPERIMENTS: dict[str, Experiment] = {
    "matrix": Experiment(
        "Continuous matrix game (paper Fig. 4b): ACPPO-PS/-D vs MAPPO and HAPPO",
        (Grid(MATRIX, ("acppo-ps", "acppo-d", "mappo", "happo"), (1, 2, 3, 4, 5), 200_000),),
    ),
    "mujoco": Experiment(
        "Multi-Agent MuJoCo (paper Fig. 2): ACPPO vs the baselines",
        (
            Grid(MUJOCO, ("acppo-ps", "acppo-d", "mappo", "happo", "ippo"), (1, 2, 3), 1_000_000),
            Grid(MUJOCO[:2], ("hatrpo", "maddpg"), (1, 2, 3), 1_000_000),
            # HATRPO on the other two tasks too: experiment 4 (Fig. 3b) compares ACPPO-PS with it
            # on every task of this experiment.
            Grid(MUJOCO[2:], ("hatrpo",), (1, 2, 3), 1_000_000),
            # The paper's own hyper-parameters (Tables 1-2), one run per task for reference.
            Grid(MUJOCO, ("acppo-ps",), (1,), 1_000_000, preset="paper"),
        ),
    ),
    "epochs": Experiment(
        "Policy epochs per iteration (paper Fig. 3a): ACPPO-PS on HalfCheetah 6x1",
        tuple(
            Grid(
                ("HalfCheetah-6x1",),
                ("acppo-ps",),
                (1, 2, 3),
                1_000_000,
                overrides={"ppo_epochs": n},
            )
            for n in (5, 10, 20, 40, 80)
        ),
    ),
    "ablation": Experiment(
        "Experiment A: ACPPO-PS's readings and alpha = 1 against IPPO with RMSprop, and ACPPO-HA's "
        "update schemes, in the paper's setting (every agent observes the state)",
        (
            *(
                Grid(ABLATION_TASKS, ("acppo-ps",), (1, 2, 3), 1_000_000, overrides=FULL_STATE | r)
                for r in READINGS.values()
            ),
            Grid(
                ABLATION_TASKS,
                ("acppo-ps",),
                (1, 2, 3),
                1_000_000,
                overrides=FULL_STATE | ENTROPY_MATCHED,
            ),
            Grid(
                ABLATION_TASKS,
                ("ippo",),
                (1, 2, 3),
                1_000_000,
                overrides=FULL_STATE | {"optimizer": "rmsprop"},
            ),
            *(
                Grid(
                    ("HalfCheetah-6x1",),
                    ("acppo-ha",),
                    (1, 2, 3),
                    1_000_000,
                    overrides=FULL_STATE | {"update_scheme": scheme},
                )
                for scheme in ("simultaneous", "sequential")
            ),
        ),
    ),
    "mujoco_state": Experiment(
        "Experiment B: the paper's comparison (Fig. 2) in the paper's setting (every agent "
        "observes the state)",
        (
            Grid(
                MUJOCO_STATE,
                ("acppo-ps", "acppo-d", "mappo", "happo", "hatrpo", "ippo"),
                (1, 2, 3),
                1_000_000,
                overrides=FULL_STATE,
            ),
        ),
    ),
    "mujoco_acppo": Experiment(
        "Experiment C: ACPPO-PS and ACPPO-D with the state critics under partial observability "
        "(agent_obsk=1), the rows that replace the earlier ACPPO rows of 'mujoco'",
        (Grid(MUJOCO, ("acppo-ps", "acppo-d"), (1, 2, 3), 1_000_000),),
    ),
    "tiny": Experiment(
        "Smoke test: matrix game, 2 algorithms x 2 seeds, 20 iterations of 100 steps",
        (
            Grid(
                MATRIX,
                ("acppo-ps", "mappo"),
                (1, 2),
                2_000,
                overrides={"num_envs": 10, "rollout_length": 10, "eval_episodes": 2},
            ),
        ),
    ),
}
"""The named experiments of ``--experiment``."""


@dataclass(frozen=True)
class Run:
    """One training run of a grid."""

    task: str
    algo: str
    preset: str
    seed: int
    total_steps: int
    overrides: tuple[tuple[str, Any], ...] = ()
    """Sorted (field, value) pairs."""

    @property
    def env(self) -> str:
        return self.task.partition("-")[0]

    @property
    def agent_conf(self) -> str | None:
        return self.task.partition("-")[2] or None

    @property
    def overrides_label(self) -> str:
        return " ".join(f"{k}={_fmt(v)}" for k, v in self.overrides)

    @property
    def name(self) -> str:
        parts = [self.task, self.algo, self.preset]
        parts += [f"{k}={_fmt(v)}" for k, v in self.overrides]
        parts += [budget_label(self.total_steps), f"s{self.seed}"]
        return "__".join(_safe(p) for p in parts)

    def as_dict(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "algo": self.algo,
            "preset": self.preset,
            "seed": self.seed,
            "total_steps": self.total_steps,
            "overrides": dict(self.overrides),
        }


def _fmt(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "-".join(_fmt(v) for v in value)
    return str(value)


def _safe(part: str) -> str:
    return "".join(c if c.isalnum() or c in "._=-" else "_" for c in part)


def budget_label(steps: int) -> str:
    """``200000`` -> ``200k``, ``1000000`` -> ``1M``, ``2500`` -> ``2500``."""
    if steps % 1_000_000 == 0:
        return f"{steps // 1_000_000}M"
    if steps % 1_000 == 0:
        return f"{steps // 1_000}k"
    return str(steps)


def expand(
    experiment: str,
    *,
    total_steps: int | None = None,
    seeds: Sequence[int] | None = None,
    only_algos: Sequence[str] | None = None,
    only_tasks: Sequence[str] | None = None,
    only_presets: Sequence[str] | None = None,
) -> list[Run]:
    """The runs of an experiment, in grid order, with the command line's replacements."""
    if experiment not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {experiment!r}; available: {sorted(EXPERIMENTS)}")
    runs: list[Run] = []
    for grid in EXPERIMENTS[experiment].grids:
        if only_presets and grid.preset not in only_presets:
            continue
        overrides = tuple(sorted(grid.overrides.items()))
        for task in grid.tasks:
            if only_tasks and task not in only_tasks:
                continue
            for algo in grid.algos:
                if only_algos and algo not in only_algos:
                    continue
                for seed in seeds or grid.seeds:
                    run = Run(
                        task, algo, grid.preset, seed, total_steps or grid.total_steps, overrides
                    )
                    if run not in runs:
                        runs.append(run)
    return runs


def build_config(run: Run):
    """The training config of ``run`` (the one the runner trains, and compares on a rerun)."""
    from acppo.registry import preset

    cfg = preset(
        run.preset,
        algo=run.algo,
        env=run.env,
        agent_conf=run.agent_conf,
        total_steps=run.total_steps,
        seed=run.seed,
        num_threads=1,
        torch_threads=1,
        progress=False,
        **dict(run.overrides),
    )
    batch = cfg.workers * cfg.num_envs * cfg.rollout_length
    return dataclasses.replace(cfg, checkpoint_every=max(1, CHECKPOINT_STEPS // batch))


def run_dir(root: str | os.PathLike, run: Run) -> Path:
    return Path(root) / run.name


# --------------------------------------------------------------------------------------------
# one run


def _comparable(config: Mapping[str, Any]) -> dict[str, Any]:
    fields = json.loads(json.dumps(dict(config)))  # tuples -> lists, as in config.json
    return {k: v for k, v in fields.items() if k not in IGNORED_FIELDS}


def status(directory: Path, cfg) -> tuple[str, str]:
    """``(state, detail)``: ``done``, ``partial``, ``new`` or ``mismatch`` (the run directory's
    config.json is not the grid's config)."""
    config_path = directory / "config.json"
    if config_path.exists():
        try:
            saved = _comparable(json.loads(config_path.read_text()))
        except (OSError, ValueError) as err:
            return "mismatch", f"unreadable config.json: {err}"
        expected = _comparable(dataclasses.asdict(cfg))
        # Fields only one side has (added to or removed from the config classes since) are
        # not compared: Trainer.resume fills in the defaults.
        diff = sorted(k for k in saved.keys() & expected.keys() if saved[k] != expected[k])
        if diff:
            shown = ", ".join(f"{k}: {saved.get(k)!r} != {expected.get(k)!r}" for k in diff[:4])
            return "mismatch", f"config.json differs from the grid's config ({shown})"
    if (directory / "eval.json").exists():
        return "done", ""
    iterations = cfg.total_steps // (cfg.workers * cfg.num_envs * cfg.rollout_length)
    if (directory / "checkpoint.pt").exists():
        return "partial", f"{_last_iteration(directory)}/{iterations} iterations logged"
    return "new", f"{iterations} iterations"


def _last_iteration(directory: Path) -> int:
    last = 0
    try:
        with (directory / "metrics.csv").open() as f:
            for row in csv.DictReader(f):
                if (row.get("iteration") or "").isdigit():
                    last = int(row["iteration"])
    except OSError:
        pass
    return last


def checkpointable(cfg) -> bool:
    """Whether the task's vector env can save its state in a checkpoint (else a run cannot be
    resumed mid-way, only restarted)."""
    from acppo import envs

    env = envs.make_env(cfg, num_envs=1)
    try:
        env.reset(seed=cfg.seed)
        return envs.env_state(env)[0] is not None
    finally:
        getattr(env, "close", lambda: None)()


def execute(run: Run, directory: str) -> dict[str, Any]:
    """Train ``run`` to the end in ``directory`` (resuming from its checkpoint if it has one).
    Runs inside a Ray task; never raises: the outcome and any error are returned."""
    start = time.perf_counter()
    result: dict[str, Any] = {"run": run.name, "dir": directory}
    try:
        from acppo.trainer import Trainer

        path = Path(directory)
        cfg = build_config(run)
        state, detail = status(path, cfg)
        if state == "mismatch":
            raise RuntimeError(detail)
        if state == "done":
            return {**result, "outcome": "skipped", "seconds": 0.0}
        path.mkdir(parents=True, exist_ok=True)
        write_json(path / RUN_FILE, run.as_dict(), indent=2)
        outcome = "finished"
        if state == "partial" and not checkpointable(cfg):
            # Trainer.resume refuses a checkpoint without the env's state (e.g. a generic
            # ParallelEnv whose instances do not pickle): the run starts again.
            outcome, result["restarted"] = "restarted", "the env cannot be checkpointed mid-run"
        elif state == "partial":
            outcome = "resumed"
        if outcome == "resumed":
            trainer = Trainer.resume(path)
            result["resumed_from"] = trainer.iteration
        else:
            # Whatever an earlier attempt left is stale (the logger would append to its
            # metrics.csv), so the run starts clean.
            for name in ("metrics.csv", "learning_curve.png", "checkpoint.pt", "checkpoint.pt.tmp"):
                (path / name).unlink(missing_ok=True)
            shutil.rmtree(path / "tensorboard", ignore_errors=True)
            trainer = Trainer(cfg, path)
        result.update(outcome=outcome, eval=trainer.train())
    except Exception as err:  # reported by the driver; the other runs go on
        result.update(outcome="failed", error=f"{type(err).__name__}: {err}")
        result["traceback"] = traceback.format_exc()
    result["seconds"] = time.perf_counter() - start
    return result


# --------------------------------------------------------------------------------------------
# the sweep


def plan(runs: Sequence[Run], root: Path) -> list[dict[str, Any]]:
    """Each run with its directory and status (``invalid`` with the error if its config
    cannot be built)."""
    rows = []
    for run in runs:
        directory = run_dir(root, run)
        try:
            cfg = build_config(run).validate()
        except Exception as err:
            rows.append(
                {
                    "run": run,
                    "dir": directory,
                    "state": "invalid",
                    "detail": f"{type(err).__name__}: {err}",
                }
            )
            continue
        state, detail = status(directory, cfg)
        rows.append({"run": run, "dir": directory, "state": state, "detail": detail})
    return rows


def _remote_callable():
    """``execute`` as a Ray remote function that workers can unpickle without this file on their
    path (imported as a module, it is shipped by value)."""
    import ray
    from ray import cloudpickle

    module = sys.modules[__name__]
    if __name__ != "__main__":
        cloudpickle.register_pickle_by_value(module)
    return ray.remote(max_retries=0)(execute)


def sweep(
    runs: Sequence[Run],
    root: str | os.PathLike,
    *,
    num_cpus: float = 1.0,
    ray_address: str | None = None,
    archive: Path | None = None,
    log=print,
) -> list[dict[str, Any]]:
    """Run what is not finished of ``runs`` as Ray tasks; one result dict per run (``outcome``:
    ``skipped``, ``finished``, ``resumed``, ``restarted`` or ``failed`` with ``error``), in
    ``runs`` order. With ``archive``, each run is archived (:func:`archive_runs`) as it ends."""
    root = Path(root)
    results: dict[str, dict[str, Any]] = {}
    todo = []
    for row in plan(runs, root):
        name = row["run"].name
        if row["state"] == "done":
            results[name] = {"run": name, "dir": str(row["dir"]), "outcome": "skipped"}
            log(f"skipped (finished): {name}")
        elif row["state"] in ("mismatch", "invalid"):
            results[name] = {
                "run": name,
                "dir": str(row["dir"]),
                "outcome": "failed",
                "error": row["detail"],
            }
            log(f"FAILED {name}: {row['detail']}")
        else:
            todo.append(row)
    if todo:
        import ray

        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        started = not ray.is_initialized()
        if started:
            ray.init(
                address=ray_address or "local",
                include_dashboard=False,
                logging_level="warning",
                **({} if ray_address else {"object_store_memory": 100 * 1024**2}),
            )
        try:
            remote = _remote_callable().options(num_cpus=num_cpus)
            futures = {remote.remote(row["run"], str(row["dir"].resolve())): row for row in todo}
            for row in todo:
                verb = "resuming" if row["state"] == "partial" else "starting"
                log(f"{verb}: {row['run'].name} ({row['detail']})")
            pending, done = list(futures), 0
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    row, done = futures[ref], done + 1
                    try:
                        result = ray.get(ref)
                    except Exception as err:  # the worker died (OOM, signal, lost node)
                        result = {
                            "run": row["run"].name,
                            "dir": str(row["dir"]),
                            "outcome": "failed",
                            "error": f"{type(err).__name__}: {err}",
                        }
                    results[result["run"]] = result
                    log(f"[{done}/{len(todo)}] {_describe(result)}")
                    if archive is not None:
                        archive_runs(root, archive, log=log)
        finally:
            if started:
                ray.shutdown()
    ordered = [results[run.name] for run in runs]
    failed = [r for r in ordered if r["outcome"] == "failed"]
    outcomes = ("finished", "resumed", "restarted", "skipped", "failed")
    counts = ", ".join(f"{sum(r['outcome'] == k for r in ordered)} {k}" for k in outcomes)
    log(f"{len(ordered)} runs: {counts}")
    for r in failed:
        log(f"  failed: {r['run']} ({r['dir']}): {r['error']}")
        if r.get("traceback"):
            log("    " + r["traceback"].rstrip().replace("\n", "\n    "))
    return ordered


ARCHIVED_FILES = ("config.json", "eval.json", "metrics.csv", RUN_FILE)
"""What ``--archive`` keeps of a finished run: enough for the summary, the curves and the
diagnostics plots, a few hundred kB (no checkpoint, no TensorBoard events)."""


def archive_runs(root: Path, archive: Path, log=print) -> int:
    """Copy the finished runs' :data:`ARCHIVED_FILES` from ``root`` to ``archive/<run>/``
    (atomically per file); returns how many runs were archived anew or updated."""
    count = 0
    for directory in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        if not all((directory / f).exists() for f in ARCHIVED_FILES):
            continue
        target = archive / directory.name
        fresh = False
        for name in ARCHIVED_FILES:
            src, dst = directory / name, target / name
            if dst.exists() and dst.read_bytes() == src.read_bytes():
                continue
            target.mkdir(parents=True, exist_ok=True)
            tmp = dst.with_name(dst.name + ".tmp")
            shutil.copyfile(src, tmp)
            os.replace(tmp, dst)
            fresh = True
        count += fresh
    if count:
        log(f"archived {count} finished run(s) to {archive}")
    return count


def restore_runs(archive: Path, root: Path, log=print) -> int:
    """Copy archived finished runs into ``root`` where ``root`` has no directory for them, so
    that a grid continued on another machine skips them and summarises them; returns how many."""
    count = 0
    for source in sorted(p for p in archive.iterdir() if p.is_dir()) if archive.is_dir() else []:
        target = root / source.name
        if target.exists() or not all((source / f).exists() for f in ARCHIVED_FILES):
            continue
        tmp = root / (source.name + ".restoring")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(source, tmp)
        os.replace(tmp, target)
        count += 1
    if count:
        log(f"restored {count} finished run(s) from {archive}")
    return count


def _describe(result: dict[str, Any]) -> str:
    name, outcome = result["run"], result["outcome"]
    if outcome == "failed":
        return f"FAILED {name}: {result['error']}"
    text = f"{outcome} {name} in {result.get('seconds', 0.0):.1f} s"
    if "resumed_from" in result:
        text += f" (from iteration {result['resumed_from']})"
    if "restarted" in result:
        text += f" (from the start: {result['restarted']})"
    evaluation = result.get("eval") or {}
    if "mean_return" in evaluation:
        text += f": eval {evaluation['mean_return']:.3f} +- {evaluation['std_return']:.3f}"
    return text


def dry_run(runs: Sequence[Run], root: Path, log=print) -> list[dict[str, Any]]:
    rows = plan(runs, root)
    width = max((len(r["run"].name) for r in rows), default=10)
    for r in rows:
        log(f"{r['state']:<9} {r['run'].name:<{width}}  {r['detail']}")
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
    log(f"{len(rows)} runs under {root}: " + ", ".join(f"{n} {k}" for k, n in counts.items()))
    return rows


# --------------------------------------------------------------------------------------------
# the summary


def _read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _float(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def wall_clock(rows: Sequence[Mapping[str, str]]) -> float:
    """Training seconds of a run: ``time/elapsed`` restarts at every sitting (resume), so the
    last value of each sitting is summed."""
    total, last = 0.0, 0.0
    for row in rows:
        elapsed = _float(row.get("time/elapsed"))
        if math.isnan(elapsed):
            continue
        if elapsed < last:
            total += last
        last = elapsed
    return total + last


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    n = len(values)
    mean = sum(values) / n
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / n)


def aggregate(root: Path, log=print) -> tuple[list[dict], list[dict]]:
    """The summary and curve rows of the finished runs under ``root``."""
    groups: dict[tuple, list[dict]] = {}
    for directory in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        if not (directory / "eval.json").exists():
            continue
        if not (directory / RUN_FILE).exists():
            log(f"summary: {directory.name} has no {RUN_FILE} (not made by this runner); left out")
            continue
        meta = json.loads((directory / RUN_FILE).read_text())
        evaluation = json.loads((directory / "eval.json").read_text())
        metrics = _read_rows(directory / "metrics.csv")
        overrides = " ".join(f"{k}={_fmt(v)}" for k, v in sorted(meta["overrides"].items()))
        key = (meta["task"], meta["algo"], meta["preset"], overrides, int(meta["total_steps"]))
        groups.setdefault(key, []).append(
            {"seed": meta["seed"], "eval": evaluation, "metrics": metrics}
        )
    summary, curves = [], []
    for key in sorted(groups, key=_group_order):
        seeds = sorted(groups[key], key=lambda s: s["seed"])
        task, algo, preset, overrides, total_steps = key
        common = {
            "task": task,
            "algo": algo,
            "preset": preset,
            "overrides": overrides,
            "total_steps": total_steps,
        }
        means = [float(s["eval"].get("mean_return", math.nan)) for s in seeds]
        clocks = [wall_clock(s["metrics"]) for s in seeds]
        steps = [int(s["metrics"][-1]["global_step"]) if s["metrics"] else 0 for s in seeds]
        eval_mean, eval_std = _mean_std(means)
        clock_mean, clock_std = _mean_std(clocks)
        summary.append(
            {
                **common,
                "seeds": len(seeds),
                "seed_list": " ".join(str(s["seed"]) for s in seeds),
                "eval_mean_return": eval_mean,
                "eval_std_return": eval_std,
                "eval_seed_returns": " ".join(f"{m:.2f}" for m in means),
                "env_steps": max(steps),
                "wall_clock_s": round(clock_mean, 2),
                "wall_clock_std_s": round(clock_std, 2),
            }
        )
        per_seed = []
        for s in seeds:
            curve = {}
            for row in s["metrics"]:
                value = _float(row.get("charts/recent_return"))
                if math.isfinite(value):
                    curve[int(row["global_step"])] = value
            per_seed.append(curve)
        for step in sorted(set.intersection(*(set(c) for c in per_seed))):
            mean, std = _mean_std([c[step] for c in per_seed])
            curves.append(
                {
                    **common,
                    "global_step": step,
                    "mean_return": mean,
                    "std_return": std,
                    "seeds": len(seeds),
                }
            )
    return summary, curves


def _group_order(key: tuple) -> tuple:
    from acppo.registry import ALGORITHMS

    task, algo, preset, overrides, total_steps = key
    algos = list(ALGORITHMS)
    # Overrides sort numerically where they are numbers (ppo_epochs=5 before ppo_epochs=10).
    parts = tuple(
        (0, float(v), "") if _is_number(v) else (1, 0.0, v)
        for v in (o.partition("=")[2] for o in overrides.split())
    )
    return (task, total_steps, preset != "tuned", algos.index(algo) if algo in algos else 99, parts)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_json(path: Path, value: Any, indent: int) -> None:
    """``path`` replaced at once (a reader never sees half a file)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=indent))
    os.replace(tmp, path)


def write_csv(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)


def summarize(root: str | os.PathLike, log=print) -> list[Path]:
    """Write ``summary.csv`` and ``curves.csv`` from the finished runs under ``root``, then the
    plots and the table from them; returns the files written."""
    root = Path(root)
    summary, curves = aggregate(root, log=log)
    if not summary:
        log(f"summary: no finished runs under {root}")
        return []
    write_csv(root / SUMMARY_FILE, SUMMARY_COLUMNS, summary)
    write_csv(root / CURVES_FILE, CURVE_COLUMNS, curves)
    return [root / SUMMARY_FILE, root / CURVES_FILE, *from_csv(root, log=log)]


def from_csv(root: str | os.PathLike, log=print) -> list[Path]:
    """The Markdown table, one ``<task>.png`` per task and, with several tasks,
    ``overview.png`` (all of them side by side) from ``summary.csv`` and ``curves.csv`` alone."""
    root = Path(root)
    for name in (SUMMARY_FILE, CURVES_FILE):
        if not (root / name).exists():
            raise FileNotFoundError(f"{root / name} not found (run --summarize first)")
    summary, curves = _read_rows(root / SUMMARY_FILE), _read_rows(root / CURVES_FILE)
    log(markdown_table(summary))
    written = []
    tasks = list(dict.fromkeys(r["task"] for r in summary))
    for task in tasks:
        written.append(plot_task(root, task, [r for r in summary if r["task"] == task], curves))
    if len(tasks) > 1:
        written.append(plot_overview(root, summary, curves))
    for path in written:
        log(f"wrote {path}")
    return written


def _with_overrides(row: Mapping[str, str], extra: str) -> dict[str, str]:
    tokens = sorted(set(row["overrides"].split()) | set(extra.split()))
    return {**row, "overrides": " ".join(tokens)}


def replace_rows(
    source: str | os.PathLike, into: str | os.PathLike, earlier: str = "", log=print
) -> list[Path]:
    """Put the summary and curve rows of ``source`` (a newer run of some algorithms) into the
    committed CSVs of ``into``, then redraw ``into``'s plots and table.

    ``into``'s rows of the algorithms that ``source`` has are earlier runs of them: with
    ``earlier`` (overrides that give those runs back, e.g. ``critic_input=obs``) they stay,
    relabelled with it, and each new row is placed before the first earlier row of its task and
    algorithm; without it they are dropped. Rows of the other algorithms are kept as they are.
    Merging again (more seeds) replaces the rows the last merge put in, which ``into``'s
    ``merged.json`` lists."""
    source, into = Path(source), Path(into)
    for path in (
        source / SUMMARY_FILE,
        source / CURVES_FILE,
        into / SUMMARY_FILE,
        into / CURVES_FILE,
    ):
        if not path.exists():
            raise FileNotFoundError(f"{path} not found (run --summarize first)")
    new_summary, new_curves = _read_rows(source / SUMMARY_FILE), _read_rows(source / CURVES_FILE)
    old_summary, old_curves = _read_rows(into / SUMMARY_FILE), _read_rows(into / CURVES_FILE)
    label = set(earlier.split())
    if label and any(label <= set(r["overrides"].split()) for r in new_summary):
        raise ValueError(
            f"the new rows of {source} already have the earlier overrides {earlier!r}: "
            "pass earlier overrides that tell them apart"
        )
    algos = {r["algo"] for r in new_summary}

    def key(row: Mapping[str, str]) -> list[str]:
        return [row["task"], *_variant(row)]

    # The rows an earlier merge put in are not earlier runs: the new source replaces them.
    merged_file = into / MERGED_FILE
    merged = json.loads(merged_file.read_text()) if merged_file.exists() else []
    replaced = [k for k in merged if k[1] in algos]

    def kept(row: Mapping[str, str]) -> dict[str, str] | None:
        """``row`` of ``into`` as it is to be kept, or None to drop it."""
        if row["algo"] not in algos:
            return dict(row)
        if not label or key(row) in replaced:
            return None
        return _with_overrides(row, earlier)  # (a no-op on a row an earlier merge labelled)

    pending: dict[tuple[str, str], list[Mapping[str, str]]] = {}
    for r in new_summary:
        pending.setdefault((r["task"], r["algo"]), []).append(r)
    summary: list[Mapping[str, str]] = []
    for r in old_summary:
        if r["algo"] in algos:
            summary.extend(pending.pop((r["task"], r["algo"]), []))
        row = kept(r)
        if row is not None:
            summary.append(row)
    summary.extend(r for rows in pending.values() for r in rows)
    curves = [row for row in map(kept, old_curves) if row is not None] + new_curves
    write_csv(into / SUMMARY_FILE, SUMMARY_COLUMNS, summary)
    write_csv(into / CURVES_FILE, CURVE_COLUMNS, curves)
    ours = [k for k in merged if k not in replaced] + [key(r) for r in new_summary]
    write_json(merged_file, ours, indent=1)
    log(f"{into}: {len(new_summary)} rows from {source} ({', '.join(sorted(algos))})")
    return [into / SUMMARY_FILE, into / CURVES_FILE, *from_csv(into, log=log)]


def markdown_table(summary: Sequence[Mapping[str, str]]) -> str:
    lines = [
        "| task | algorithm | preset | overrides | env steps | seeds | eval return (mean ± std) | per seed | wall-clock (min) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        # Summaries written before the per-seed column have none: "-".
        per_seed = " / ".join(f"{float(v):.0f}" for v in r.get("eval_seed_returns", "").split())
        lines.append(
            f"| {r['task']} | {r['algo']} | {r['preset']} | {r['overrides'] or '-'} "
            f"| {budget_label(int(r['env_steps']))} | {r['seeds']} "
            f"| {_mean_pm_std(r['eval_mean_return'], r['eval_std_return'], int(r['seeds']))} "
            f"| {per_seed or '-'} | {float(r['wall_clock_s']) / 60:.1f} |"
        )
    return "\n".join(lines)


def short_numbers(text: str) -> str:
    """Long decimals cut to 4 significant digits for a legend (``entropy_coef=0.008333``)."""
    return re.sub(r"\d+\.\d{6,}", lambda m: f"{float(m.group()):.4g}", text)


def _mean_pm_std(mean: str | float, std: str | float, seeds: int) -> str:
    """``"2513.40 ± 484.93"``; one seed has no spread, so just its value."""
    if seeds < 2:
        return f"{float(mean):.2f}"
    return f"{float(mean):.2f} ± {float(std):.2f}"


def _variant(row: Mapping[str, str]) -> tuple[str, str, str, str]:
    return (row["algo"], row["preset"], row["overrides"], row["total_steps"])


def plot_task(
    root: Path, task: str, summary: Sequence[Mapping[str, str]], curves: Sequence[Mapping[str, str]]
) -> Path:
    """``<root>/<task>.png``: per variant the mean over seeds and a ±std band, x = env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.set_title(_draw_task(ax, task, summary, curves), fontsize="medium")
    ax.legend(fontsize="small")
    fig.tight_layout()
    out = root / f"{_safe(task)}.png"
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_overview(
    root: Path, summary: Sequence[Mapping[str, str]], curves: Sequence[Mapping[str, str]]
) -> Path:
    """``<root>/overview.png``: every task's curves side by side, one panel per task, each
    algorithm in the same colour on every panel, one legend for all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(r["task"] for r in summary))
    cols = min(2, len(tasks))
    rows = math.ceil(len(tasks) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 4.2 * rows), squeeze=False)
    handles: dict[str, Any] = {}
    for ax, task in zip(axes.flat, tasks):
        mine = [r for r in summary if r["task"] == task]
        _draw_task(ax, task, mine, curves)
        counts = sorted({int(r["seeds"]) for r in mine})
        seeds = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
        ax.set_title(f"{task} ({seeds} seed{'s' if counts[-1] > 1 else ''} per curve)", fontsize=10)
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    for ax in axes.flat[len(tasks) :]:
        ax.set_visible(False)
    budgets = ", ".join(budget_label(b) for b in sorted({int(r["total_steps"]) for r in summary}))
    presets = " / ".join(dict.fromkeys(r["preset"] for r in summary))
    fig.suptitle(f"{budgets} env steps, {presets} presets; mean ± std over seeds", fontsize=11)
    # As many legend columns as the longest label leaves room for (about 14 characters an inch
    # at this size), and the figure taller by the legend's rows (about 0.25 inch each).
    width = max(len(label) for label in handles) + 6
    ncol = max(1, min(len(handles), 7, int(6.5 * cols * 14) // width))
    legend = 0.25 * math.ceil(len(handles) / ncol) + 0.2
    height = 4.2 * rows + legend
    fig.set_size_inches(6.5 * cols, height)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=ncol)
    fig.tight_layout(rect=(0, legend / height, 1, 0.97))
    out = root / "overview.png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _style(algo: str, preset: str) -> dict[str, Any]:
    """The same colour for an algorithm on every plot; variants of another preset dashed."""
    import matplotlib

    from acppo.registry import ALGORITHMS

    algos = list(ALGORITHMS)
    colours = matplotlib.colormaps["tab10"].colors
    colour = colours[algos.index(algo) % len(colours)] if algo in algos else "black"
    return {"color": colour, "linestyle": "-" if preset == "tuned" else "--"}


VARIANT_LINES = ("-", ":", "-.")  # the variants of one algorithm and preset, in row order


def _variant_style(k: int, row: Mapping[str, str]) -> dict[str, Any]:
    """The ``k``-th variant's colour on a plot of one algorithm's variants."""
    import matplotlib

    colours = matplotlib.colormaps["tab10"].colors
    return {
        "color": colours[k % len(colours)],
        "linestyle": "-" if row["preset"] == "tuned" else "--",
    }


def _line_styles(summary: Sequence[Mapping[str, str]]) -> list[dict[str, Any]]:
    """One style per row. An algorithm keeps its colour across plots (another preset dashed)
    while it has at most ``len(VARIANT_LINES)`` variants per preset: the first of them solid,
    the next (rows with other overrides, e.g. an earlier reading) dotted and dash-dotted. A
    plot with more variants of one algorithm (an ablation: ppo_epochs=5, 10, ...) gives every
    row its own colour instead."""
    index: dict[tuple[str, str], int] = {}
    nth = []
    for row in summary:
        key = (row["algo"], row["preset"])
        nth.append(index.get(key, 0))
        index[key] = nth[-1] + 1
    if max(index.values(), default=0) > len(VARIANT_LINES):
        return [_variant_style(k, row) for k, row in enumerate(summary)]
    styles = []
    for k, row in zip(nth, summary):
        style = _style(row["algo"], row["preset"])
        if k:
            style["linestyle"] = VARIANT_LINES[k]
        styles.append(style)
    return styles


def _draw_task(
    ax, task: str, summary: Sequence[Mapping[str, str]], curves: Sequence[Mapping[str, str]]
) -> str:
    """Draw one task's variants on ``ax``; returns the title that describes them."""
    presets = list(dict.fromkeys(r["preset"] for r in summary))
    budgets = sorted({int(r["total_steps"]) for r in summary})
    seeds = sorted({int(r["seeds"]) for r in summary})
    # Overrides that every line has go into the title, the others into the labels.
    shared = set.intersection(*(set(r["overrides"].split()) for r in summary))
    styles = _line_styles(summary)
    for k, row in enumerate(summary):
        variant = _variant(row)
        points = [c for c in curves if c["task"] == task and _variant(c) == variant]
        if not points:
            continue
        x = [int(c["global_step"]) for c in points]
        mean = [float(c["mean_return"]) for c in points]
        std = [float(c["std_return"]) for c in points]
        # Labels name presets other than tuned, so one label means one variant on every plot.
        label = row["algo"] if row["preset"] == "tuned" else f"{row['algo']} ({row['preset']})"
        own = [o for o in row["overrides"].split() if o not in shared]
        if own:
            label += " " + short_numbers(" ".join(own))
        if len(budgets) > 1:
            label += f" {budget_label(int(row['total_steps']))}"
        (line,) = ax.plot(x, mean, label=label, marker="o" if len(x) < 2 else None, **styles[k])
        ax.fill_between(
            x,
            [m - s for m, s in zip(mean, std)],
            [m + s for m, s in zip(mean, std)],
            color=line.get_color(),
            alpha=0.2,
            linewidth=0,
        )
    budget = ", ".join(budget_label(b) for b in budgets)
    over = f"{seeds[0]} seed{'s' if seeds[0] > 1 else ''}" if len(seeds) == 1 else "seeds"
    title = f"{task}: {budget} env steps, {' / '.join(presets)} preset (mean ± std over {over})"
    if shared:
        title += "\n" + " ".join(o for o in summary[0]["overrides"].split() if o in shared)
    ax.set_xlabel("env steps")
    ax.set_ylabel("episodic return (last 20 episodes)")
    ax.grid(alpha=0.3)
    return title


# --------------------------------------------------------------------------------------------
# the command line


def parser() -> argparse.ArgumentParser:
    experiments = "; ".join(f"{k}: {e.description}" for k, e in EXPERIMENTS.items())
    p = argparse.ArgumentParser(
        prog="reproduce.py",
        description=__doc__.split("\n\n")[0],
        epilog=f"experiments: {experiments}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--experiment",
        default="matrix",
        choices=sorted(EXPERIMENTS),
        help="grid to run (default matrix)",
    )
    p.add_argument(
        "--root",
        type=Path,
        default=None,
        help="run directories and summary (default runs/reproduce/<experiment>)",
    )
    p.add_argument(
        "--total-steps",
        type=int,
        default=None,
        help="env steps per run instead of the grid's (a cheaper version)",
    )
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="seeds instead of the grid's")
    p.add_argument(
        "--only-algos", nargs="+", default=None, metavar="ALGO", help="only these algorithms"
    )
    p.add_argument(
        "--only-tasks",
        nargs="+",
        default=None,
        metavar="TASK",
        help="only these tasks (e.g. HalfCheetah-6x1)",
    )
    p.add_argument(
        "--only-presets",
        nargs="+",
        default=None,
        choices=PRESETS,
        metavar="PRESET",
        help=f"only the grids of these presets ({', '.join(PRESETS)}); with --seeds, "
        "'--only-presets tuned' keeps the one-seed paper grid out",
    )
    p.add_argument(
        "--num-cpus", type=float, default=1.0, help="CPUs reserved per run (Ray task), default 1"
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster to use (e.g. auto, host:6379); default: a local instance",
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the runs and their status; run nothing"
    )
    p.add_argument(
        "--summarize", action="store_true", help="only write the summary of the finished runs"
    )
    p.add_argument(
        "--archive",
        type=Path,
        default=None,
        help="keep the finished runs' small files (config, eval, metrics) here, e.g. "
        "docs/results/<experiment>/runs, and restore them into the root before a sweep, so a "
        "grid continues across machines without its run directories",
    )
    p.add_argument(
        "--replace-in",
        type=Path,
        default=None,
        metavar="DIR",
        help="with --summarize: put this root's rows into DIR's summary.csv and curves.csv "
        "(e.g. docs/results/mujoco) in place of DIR's rows of the same algorithms, then redraw "
        "DIR's plots",
    )
    p.add_argument(
        "--earlier-overrides",
        default="",
        metavar="OVERRIDES",
        help="with --replace-in: keep DIR's earlier rows of those algorithms, labelled with these "
        "overrides (the ones that give those runs back, e.g. 'critic_input=obs'); without it "
        "they are dropped",
    )
    p.add_argument(
        "--from-csv",
        action="store_true",
        help="only redraw the plots and table from <root>/summary.csv and curves.csv",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    root = args.root or Path("runs") / "reproduce" / args.experiment
    if args.replace_in is not None and not args.summarize:
        print("error: --replace-in works with --summarize", file=sys.stderr)
        return 2
    if args.earlier_overrides and args.replace_in is None:
        print("error: --earlier-overrides works with --replace-in DIR", file=sys.stderr)
        return 2
    if args.from_csv:
        try:
            from_csv(root)
        except FileNotFoundError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        return 0
    if args.archive is not None:
        root.mkdir(parents=True, exist_ok=True)
        restore_runs(args.archive, root)
    if args.summarize:
        written = summarize(root)
        if args.archive is not None:
            archive_runs(root, args.archive)
        if written and args.replace_in is not None:
            try:
                replace_rows(root, args.replace_in, args.earlier_overrides)
            except (FileNotFoundError, ValueError) as err:
                print(f"error: {err}", file=sys.stderr)
                return 2
        return 0 if written else 1
    from acppo.registry import ALGORITHMS

    unknown = [a for a in args.only_algos or () if a not in ALGORITHMS]
    if unknown:
        print(
            f"error: unknown algorithms {unknown}; available: {sorted(ALGORITHMS)}", file=sys.stderr
        )
        return 2
    runs = expand(
        args.experiment,
        total_steps=args.total_steps,
        seeds=args.seeds,
        only_algos=args.only_algos,
        only_tasks=args.only_tasks,
        only_presets=args.only_presets,
    )
    if not runs:
        print("error: no run matches the filters", file=sys.stderr)
        return 2
    if args.dry_run:
        dry_run(runs, root)
        return 0
    try:
        results = sweep(
            runs,
            root,
            num_cpus=args.num_cpus,
            ray_address=args.ray_address,
            archive=args.archive,
        )
    except KeyboardInterrupt:
        print("interrupted: run the same command again to resume", file=sys.stderr)
        return 130
    summarize(root)
    return 1 if any(r["outcome"] == "failed" for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
