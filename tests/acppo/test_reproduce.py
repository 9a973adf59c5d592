"""The sweep runner ``benchmarks/reproduce.py`` on its ``tiny`` grid (matrix game, ACPPO-PS and
MAPPO x 2 seeds, 20 iterations of 100 steps) with a local Ray instance.

One Ray session covers everything that trains: three fresh runs; two runs interrupted beforehand
(``Trainer.train(max_iterations=k)`` with the runner's config) that must end with the metrics of
an uninterrupted run, both resumed from their checkpoints: one of the grid (the matrix game, on
the generic ParallelEnv adapter) and a tiny HalfCheetah run (the fast vector env);
and one run that fails and must be reported without stopping the others. A second invocation of the CLI must skip the finished runs (without
starting Ray) and leave their files untouched; the summary must write the CSVs and the plot,
and redraw the plot from the CSVs alone.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import shutil
import sys
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("torch")
pytest.importorskip("mujoco")
pytest.importorskip("matplotlib")

from acppo.trainer import TIMING_KEYS, Trainer  # noqa: E402

pytestmark = pytest.mark.filterwarnings(
    "ignore:Converting a tensor with requires_grad=True to a scalar:UserWarning"
)

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "reproduce.py"
# A MuJoCo run of a few seconds: 2 envs x 20 steps per iteration, episodes of 30 steps.
TINY_MUJOCO = (
    ("critic_epochs", 1),
    ("eval_episodes", 2),
    ("hidden_sizes", (16,)),
    ("max_cycles", 30),
    ("num_envs", 2),
    ("num_minibatches", 2),
    ("ppo_epochs", 2),
    ("rollout_length", 20),
)


@pytest.fixture(scope="module")
def reproduce():
    spec = importlib.util.spec_from_file_location("reproduce", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["reproduce"] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("reproduce", None)


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def reproducible(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in rows]


def snapshot(directories: list[Path]) -> dict[str, tuple[int, bytes]]:
    """Every file under the run directories: modification time and contents."""
    return {
        str(p): (p.stat().st_mtime_ns, p.read_bytes())
        for d in directories
        for p in sorted(d.rglob("*"))
        if p.is_file()
    }


def test_grids_are_the_issues(reproduce):
    """The experiments' sizes, the run names, and the configs the runner builds."""
    count = {name: len(reproduce.expand(name)) for name in reproduce.EXPERIMENTS}
    # matrix: 4 algos x 5 seeds; mujoco: 4 tasks x 5 algos x 3 seeds, HATRPO on 4 tasks and
    # MADDPG on 2 (3 seeds each) and 4 paper runs; epochs: 5 values x 3 seeds; tiny: 2 x 2;
    # ablation: 2 tasks x (6 readings + the entropy-matched control + IPPO-RMSprop) + 2 ACPPO-HA
    # schemes, 3 seeds; mujoco_state:
    # 4 tasks x 6 algos x 3 seeds; mujoco_acppo: 4 tasks x 2 algos x 3 seeds.
    assert count == {
        "matrix": 20,
        "mujoco": 82,
        "epochs": 15,
        "tiny": 4,
        "ablation": 54,
        "mujoco_state": 72,
        "mujoco_acppo": 24,
    }
    for name in ("ablation", "mujoco_state"):  # the paper's setting: every agent sees the state
        assert all(reproduce.build_config(r).agent_obsk is None for r in reproduce.expand(name))
    ablation = {r.name for r in reproduce.expand("ablation", seeds=[1])}
    assert "Ant-4x2__acppo-ps__tuned__agent_obsk=None__coefficient=one__1M__s1" in ablation
    assert "HalfCheetah-6x1__ippo__tuned__agent_obsk=None__optimizer=rmsprop__1M__s1" in ablation
    matched = "Ant-4x2__acppo-ps__tuned__agent_obsk=None__coefficient=one__entropy_coef="
    assert any(name.startswith(matched) for name in ablation)
    # The entropy-matched control follows the tuned preset: its bonus over the upper clip.
    tuned = reproduce.build_config(
        next(r for r in reproduce.expand("ablation") if r.algo == "acppo-ps")
    )
    assert reproduce.ENTROPY_MATCHED["entropy_coef"] == tuned.entropy_coef / (1 + tuned.alpha_eps)
    runs = reproduce.expand("epochs", total_steps=20_000, seeds=[7])
    assert [r.name for r in runs][:2] == [
        "HalfCheetah-6x1__acppo-ps__tuned__ppo_epochs=5__20k__s7",
        "HalfCheetah-6x1__acppo-ps__tuned__ppo_epochs=10__20k__s7",
    ]
    cfg = reproduce.build_config(runs[1])
    assert (cfg.env, cfg.agent_conf, cfg.ppo_epochs, cfg.total_steps, cfg.seed) == (
        "HalfCheetah",
        "6x1",
        10,
        20_000,
        7,
    )
    assert (cfg.torch_threads, cfg.num_threads, cfg.progress) == (1, 1, False)
    paper = [r for r in reproduce.expand("mujoco") if r.preset == "paper"]
    assert {r.algo for r in paper} == {"acppo-ps"} and len(paper) == 4
    only = reproduce.expand("mujoco", only_algos=["maddpg"])
    assert {r.task for r in only} == {"HalfCheetah-6x1", "Walker2d-2x3"}
    hatrpo = reproduce.expand("mujoco", only_algos=["hatrpo"])
    assert len(hatrpo) == 12 and {r.task for r in hatrpo} == set(reproduce.MUJOCO)
    # --seeds replaces every grid's seeds; --only-presets keeps the one-seed paper grid out.
    reseeded = reproduce.expand("mujoco", seeds=[2], only_algos=["acppo-ps"])
    assert {r.preset for r in reseeded} == {"tuned", "paper"}
    tuned = reproduce.expand("mujoco", seeds=[2], only_algos=["acppo-ps"], only_presets=["tuned"])
    assert [r.preset for r in tuned] == ["tuned"] * 4 and {r.seed for r in tuned} == {2}


def test_sweep_resume_skip_and_summary(reproduce, tmp_path, capsys, monkeypatch):
    root = tmp_path / "tiny"
    runs = reproduce.expand("tiny")
    assert len(runs) == 4 and {r.algo for r in runs} == {"acppo-ps", "mappo"}
    dirs = [reproduce.run_dir(root, r) for r in runs]

    # Interrupted runs (Trainer.train(max_iterations=k) with the runner's config), and the same
    # runs uninterrupted elsewhere: a grid run of the matrix game (the generic adapter) and a
    # MuJoCo run (the fast vector env), both resumed exactly.
    mujoco = reproduce.Run("HalfCheetah-6x1", "acppo-ps", "tuned", 1, 5 * 40, TINY_MUJOCO)
    interrupted = {runs[3]: 10, mujoco: 2}
    for run, k in interrupted.items():
        cfg = reproduce.build_config(run)
        partial = Trainer(cfg, reproduce.run_dir(root, run)).train(max_iterations=k)
        assert partial == {"iteration": k, "complete": False}
        Trainer(cfg, tmp_path / "reference" / run.name).train()

    reproduce.dry_run([*runs, mujoco], root)
    listing = capsys.readouterr().out
    assert f"partial   {runs[3].name}" in listing and f"partial   {mujoco.name}" in listing
    assert "3 new, 2 partial" in listing

    # One Ray session: the grid, the MuJoCo run and a run that fails inside its Ray task.
    broken = reproduce.Run("NoSuchRobot-2x2", "mappo", "tuned", 1, 2000, runs[0].overrides)
    results = reproduce.sweep([*runs, mujoco, broken], root, num_cpus=1)
    outcomes = {r["run"]: r["outcome"] for r in results}
    assert outcomes == {
        runs[0].name: "finished",
        runs[1].name: "finished",
        runs[2].name: "finished",
        runs[3].name: "resumed",
        mujoco.name: "resumed",
        broken.name: "failed",
    }
    assert results[3]["resumed_from"] == 10 and results[4]["resumed_from"] == 2
    assert "NoSuchRobot" in results[5]["error"]
    out = capsys.readouterr().out
    assert f"FAILED {broken.name}" in out and "1 failed" in out
    assert not (root / broken.name / "eval.json").exists()
    for d in dirs:
        assert (d / "eval.json").exists() and (d / "learning_curve.png").exists()

    # The interrupted runs end exactly where the uninterrupted ones do.
    for run in interrupted:
        done, reference = reproduce.run_dir(root, run), tmp_path / "reference" / run.name
        assert reproducible(read_csv(done / "metrics.csv")) == reproducible(
            read_csv(reference / "metrics.csv")
        ), run.name
        assert json.loads((done / "eval.json").read_text()) == json.loads(
            (reference / "eval.json").read_text()
        ), run.name

    # A second invocation (the CLI, as a user would) skips everything without starting Ray.
    shutil.rmtree(root / broken.name)
    shutil.rmtree(reproduce.run_dir(root, mujoco))
    before = snapshot(dirs)

    def no_ray(*args, **kwargs):
        raise AssertionError("ray.init called although every run is finished")

    monkeypatch.setattr(ray, "init", no_ray)
    assert reproduce.main(["--experiment", "tiny", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    for run in runs:
        assert f"skipped (finished): {run.name}" in out
    assert "4 runs: 0 finished, 0 resumed, 0 restarted, 4 skipped, 0 failed" in out
    assert snapshot(dirs) == before

    # The summary (also written by that invocation): one row per algorithm, over both seeds.
    summary = read_csv(root / "summary.csv")
    assert [(r["task"], r["algo"], r["preset"], r["seeds"]) for r in summary] == [
        ("matrix_game", "acppo-ps", "tuned", "2"),
        ("matrix_game", "mappo", "tuned", "2"),
    ]
    for row, pair in zip(summary, (dirs[:2], dirs[2:])):
        means = [json.loads((d / "eval.json").read_text())["mean_return"] for d in pair]
        assert float(row["eval_mean_return"]) == pytest.approx(sum(means) / 2)
        assert float(row["eval_std_return"]) == pytest.approx(abs(means[0] - means[1]) / 2)
        assert row["eval_seed_returns"] == " ".join(f"{m:.2f}" for m in means)  # seeds 1, 2
        assert row["env_steps"] == row["total_steps"] == "2000"
        assert float(row["wall_clock_s"]) > 0
    curves = read_csv(root / "curves.csv")
    assert len(curves) == 2 * 20  # every iteration ends episodes of the one-step game
    first = [r for r in curves if r["algo"] == "mappo"][0]
    seeds = [read_csv(d / "metrics.csv")[0]["charts/recent_return"] for d in dirs[2:]]
    assert first["global_step"] == "100"
    assert float(first["mean_return"]) == pytest.approx(sum(map(float, seeds)) / 2)
    png = root / "matrix_game.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # --from-csv redraws the plot from the two CSVs, without any run directory.
    docs = tmp_path / "docs"
    docs.mkdir()
    for name in ("summary.csv", "curves.csv"):
        shutil.copy(root / name, docs / name)
    assert reproduce.main(["--root", str(docs), "--from-csv"]) == 0
    assert (docs / "matrix_game.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = capsys.readouterr().out
    assert (
        "| matrix_game | acppo-ps | tuned |" in table and "| matrix_game | mappo | tuned |" in table
    )


def test_wall_clock_sums_the_sittings(reproduce):
    rows = [{"time/elapsed": str(t)} for t in (1.0, 2.0, 3.0, 0.5, 1.5, "nan")]
    assert reproduce.wall_clock(rows) == pytest.approx(4.5)
    assert math.isclose(reproduce.wall_clock([]), 0.0)


def test_table_gives_one_seed_no_spread(reproduce):
    row = {"task": "t", "algo": "mappo", "preset": "tuned", "overrides": "", "env_steps": "1000"}
    row |= {"eval_mean_return": "12.5", "eval_std_return": "0.0", "wall_clock_s": "60"}
    assert "| 12.50 | - | 1.0 |" in reproduce.markdown_table([{**row, "seeds": "1"}])
    row["eval_seed_returns"] = "9.25 15.75"
    two = reproduce.markdown_table([{**row, "seeds": "2", "eval_std_return": "3.25"}])
    assert "| 12.50 ± 3.25 | 9 / 16 | 1.0 |" in two


def test_several_tasks_get_an_overview_with_one_colour_per_algorithm(reproduce, tmp_path):
    base = {"preset": "tuned", "overrides": "", "total_steps": "1000", "env_steps": "1000"}
    base |= {"seeds": "2", "seed_list": "1 2", "eval_std_return": "1", "wall_clock_s": "1"}
    base |= {"wall_clock_std_s": "0"}
    summary, curves = [], []
    for task in ("A-1x1", "B-1x1"):
        for algo in ("mappo", "happo"):
            summary.append({**base, "task": task, "algo": algo, "eval_mean_return": "1"})
            for step in (500, 1000):
                curves.append(
                    {"task": task, "algo": algo, "preset": "tuned", "overrides": "", "seeds": "2"}
                    | {"total_steps": "1000", "global_step": str(step)}
                    | {"mean_return": "1", "std_return": "0.5"}
                )
    reproduce.write_csv(tmp_path / "summary.csv", reproduce.SUMMARY_COLUMNS, summary)
    reproduce.write_csv(tmp_path / "curves.csv", reproduce.CURVE_COLUMNS, curves)
    written = reproduce.from_csv(tmp_path, log=lambda _: None)
    assert [p.name for p in written] == ["A-1x1.png", "B-1x1.png", "overview.png"]
    assert (tmp_path / "overview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert reproduce._style("mappo", "tuned") != reproduce._style("happo", "tuned")
    assert reproduce._style("mappo", "paper")["linestyle"] == "--"


def test_line_styles_keep_an_algorithms_colour_for_a_few_variants(reproduce):
    """An earlier reading beside the new rows keeps its algorithm's colour, dotted; an ablation
    (more variants of one algorithm than line styles) gets a colour per row."""

    def rows(*specs):
        return [{"algo": a, "preset": p, "overrides": o} for a, p, o in specs]

    styles = reproduce._line_styles(
        rows(("acppo-ps", "tuned", ""), ("acppo-ps", "tuned", "x=1"), ("acppo-ps", "paper", "x=1"))
        + rows(("mappo", "tuned", ""))
    )
    colour = reproduce._style("acppo-ps", "tuned")["color"]
    assert [s["color"] for s in styles[:3]] == [colour] * 3
    assert [s["linestyle"] for s in styles] == ["-", ":", "--", "-"]
    assert styles[3] == reproduce._style("mappo", "tuned")
    ablation = reproduce._line_styles(rows(*(("acppo-ps", "tuned", f"e={k}") for k in range(4))))
    assert len({s["color"] for s in ablation}) == 4


def _write_grid(reproduce, directory, rows):
    """summary.csv and curves.csv of ``rows`` = (task, algo, preset, overrides, mean return)."""
    directory.mkdir()
    summary, curves = [], []
    for task, algo, preset, overrides, mean in rows:
        key = {"task": task, "algo": algo, "preset": preset, "overrides": overrides}
        key |= {"total_steps": "1000"}
        summary.append(
            key
            | {"env_steps": "1000", "seeds": "1", "seed_list": "1", "eval_mean_return": mean}
            | {"eval_std_return": "0", "wall_clock_s": "1", "wall_clock_std_s": "0"}
        )
        for step in (500, 1000):
            curves.append(
                key
                | {"global_step": str(step), "mean_return": mean, "std_return": "0"}
                | {"seeds": "1"}
            )
    reproduce.write_csv(directory / "summary.csv", reproduce.SUMMARY_COLUMNS, summary)
    reproduce.write_csv(directory / "curves.csv", reproduce.CURVE_COLUMNS, curves)


def test_replace_rows_keeps_the_earlier_ones_labelled_beside_the_new(reproduce, tmp_path):
    """Experiment C's ACPPO rows go into experiment 2's CSVs: each new row before the earlier
    rows of its task and algorithm, which keep their values under the overrides that give
    them back; other algorithms' rows are untouched; a second merge replaces the first's rows;
    without a label the earlier rows go."""
    _write_grid(
        reproduce,
        tmp_path / "old",
        [
            ("A-1x1", "acppo-ps", "tuned", "", "1"),
            ("A-1x1", "acppo-ps", "paper", "", "2"),
            ("A-1x1", "mappo", "tuned", "", "3"),
            ("B-1x1", "acppo-ps", "tuned", "", "4"),
        ],
    )
    _write_grid(
        reproduce,
        tmp_path / "new",
        [("A-1x1", "acppo-ps", "tuned", "", "10"), ("C-1x1", "acppo-ps", "tuned", "", "30")],
    )
    into = tmp_path / "into"
    shutil.copytree(tmp_path / "old", into)
    written = reproduce.replace_rows(tmp_path / "new", into, "value_clip=False critic_input=obs")
    rows = reproduce._read_rows(into / "summary.csv")
    got = [(r["task"], r["algo"], r["preset"], r["overrides"], r["eval_mean_return"]) for r in rows]
    earlier = "critic_input=obs value_clip=False"
    assert got == [
        ("A-1x1", "acppo-ps", "tuned", "", "10"),
        ("A-1x1", "acppo-ps", "tuned", earlier, "1"),
        ("A-1x1", "acppo-ps", "paper", earlier, "2"),
        ("A-1x1", "mappo", "tuned", "", "3"),
        ("B-1x1", "acppo-ps", "tuned", earlier, "4"),
        ("C-1x1", "acppo-ps", "tuned", "", "30"),
    ]
    curves = reproduce._read_rows(into / "curves.csv")
    labelled = {(c["task"], c["preset"], c["overrides"], c["mean_return"]) for c in curves}
    assert ("A-1x1", "tuned", earlier, "1") in labelled
    assert ("A-1x1", "tuned", "", "10") in labelled and len(curves) == 2 * len(rows)
    assert [p.name for p in written][-1] == "overview.png"

    # Merging again (the new grid has more seeds now) replaces the last merge's rows.
    _write_grid(reproduce, tmp_path / "newer", [("A-1x1", "acppo-ps", "tuned", "", "11")])
    reproduce.replace_rows(tmp_path / "newer", into, earlier, log=lambda _: None)
    again = reproduce._read_rows(into / "summary.csv")
    got = [(r["task"], r["preset"], r["overrides"], r["eval_mean_return"]) for r in again]
    assert got == [
        ("A-1x1", "tuned", "", "11"),
        ("A-1x1", "tuned", earlier, "1"),
        ("A-1x1", "paper", earlier, "2"),
        ("A-1x1", "tuned", "", "3"),
        ("B-1x1", "tuned", earlier, "4"),
    ]
    assert len(reproduce._read_rows(into / "curves.csv")) == 2 * len(again)

    shutil.rmtree(into)
    shutil.copytree(tmp_path / "old", into)
    reproduce.replace_rows(tmp_path / "new", into, log=lambda _: None)
    got = [(r["task"], r["algo"]) for r in reproduce._read_rows(into / "summary.csv")]
    assert got == [("A-1x1", "acppo-ps"), ("A-1x1", "mappo"), ("C-1x1", "acppo-ps")]
    # Earlier rows that already carry the label would take the new rows' names: refused, and
    # nothing is written.
    _write_grid(reproduce, tmp_path / "same", [("A-1x1", "acppo-ps", "tuned", earlier, "5")])
    before = (tmp_path / "same" / "summary.csv").read_bytes()
    with pytest.raises(ValueError, match="tell them apart"):
        reproduce.replace_rows(tmp_path / "same", tmp_path / "same", earlier, log=lambda _: None)
    assert (tmp_path / "same" / "summary.csv").read_bytes() == before


def test_replace_in_on_the_command_line(reproduce, tmp_path, capsys):
    """The flags' misuse is refused with what to do; a missing target names the file."""
    argv = ["--experiment", "tiny", "--root", str(tmp_path / "root")]
    assert reproduce.main([*argv, "--replace-in", str(tmp_path)]) == 2
    assert "--replace-in works with --summarize" in capsys.readouterr().err
    assert reproduce.main([*argv, "--summarize", "--earlier-overrides", "x=1"]) == 2
    assert "--earlier-overrides works with --replace-in" in capsys.readouterr().err
    _write_grid(reproduce, tmp_path / "root", [("A-1x1", "mappo", "tuned", "", "1")])
    missing = tmp_path / "missing"
    with pytest.raises(FileNotFoundError, match="missing/summary.csv not found"):
        reproduce.replace_rows(tmp_path / "root", missing, log=lambda _: None)


def test_changed_config_is_reported_not_touched(reproduce, tmp_path, capsys):
    """A run directory made with another config is a failure to report, not a run to resume;
    no Ray is needed to find that out."""
    run = reproduce.expand("tiny")[0]
    directory = reproduce.run_dir(tmp_path, run)
    directory.mkdir(parents=True)
    fields = reproduce.build_config(run).__dict__ | {"actor_lr": 0.123}
    (directory / "config.json").write_text(json.dumps(fields))
    results = reproduce.sweep([run], tmp_path)
    assert results[0]["outcome"] == "failed" and "actor_lr" in results[0]["error"]
    assert sorted(p.name for p in directory.iterdir()) == ["config.json"]
    assert reproduce.main(["--experiment", "tiny", "--root", str(tmp_path), "--dry-run"]) == 0
    assert f"mismatch  {run.name}" in capsys.readouterr().out


def test_run_whose_env_cannot_be_saved_is_restarted(reproduce, tmp_path, monkeypatch):
    """A checkpoint without the env's state (an env whose instances do not pickle) cannot be
    resumed: the runner starts the run again, and it ends as an uninterrupted run does."""
    import acppo.envs

    monkeypatch.setattr(acppo.envs, "env_state", lambda env: (None, "instances do not pickle"))
    run = reproduce.expand("tiny")[0]
    directory = reproduce.run_dir(tmp_path / "grid", run)
    cfg = reproduce.build_config(run)
    assert not reproduce.checkpointable(cfg)
    Trainer(cfg, directory).train(max_iterations=5)
    with pytest.raises(ValueError, match="instances do not pickle"):
        Trainer.resume(directory)
    result = reproduce.execute(run, str(directory))  # in this process: no Ray task
    assert result["outcome"] == "restarted", result
    Trainer(cfg, tmp_path / "reference").train()
    assert reproducible(read_csv(directory / "metrics.csv")) == reproducible(
        read_csv(tmp_path / "reference" / "metrics.csv")
    )


def test_only_presets_on_the_command_line(reproduce, tmp_path, capsys):
    argv = ["--experiment", "mujoco", "--root", str(tmp_path), "--dry-run"]
    assert reproduce.main([*argv, "--seeds", "2", "--only-presets", "paper"]) == 0
    listed = [line.split()[1] for line in capsys.readouterr().out.splitlines()[:-1]]
    assert len(listed) == 4 and all("__acppo-ps__paper__1M__s2" in name for name in listed)
    with pytest.raises(SystemExit) as exit_info:
        reproduce.main([*argv, "--only-presets", "tunned"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'tunned'" in capsys.readouterr().err


def test_archive_keeps_finished_runs_and_a_new_machine_continues_from_it(reproduce, tmp_path):
    """``--archive``: the finished runs' small files are kept; on a machine without the run
    directories, they are restored, skipped and summarised like the originals."""
    root, archive = tmp_path / "root", tmp_path / "archive"
    runs = reproduce.expand("tiny")[:2]
    for run in runs[:1]:  # one finished run, one not started
        Trainer(reproduce.build_config(run), reproduce.run_dir(root, run)).train()
        (reproduce.run_dir(root, run) / reproduce.RUN_FILE).write_text(json.dumps(run.as_dict()))
    assert reproduce.archive_runs(root, archive) == 1
    kept = archive / runs[0].name
    assert sorted(p.name for p in kept.iterdir()) == sorted(reproduce.ARCHIVED_FILES)
    assert reproduce.archive_runs(root, archive) == 0  # unchanged: nothing copied again

    fresh = tmp_path / "fresh"  # the next machine: no run directories
    assert reproduce.restore_runs(archive, fresh) == 1
    plan = {row["run"].name: row["state"] for row in reproduce.plan(runs, fresh)}
    assert plan == {runs[0].name: "done", runs[1].name: "new"}
    assert reproduce.summarize(fresh)
    summary = read_csv(fresh / "summary.csv")
    assert [(r["algo"], r["seeds"]) for r in summary] == [("acppo-ps", "1")]
    # A run directory already there is never overwritten by the archive.
    (fresh / runs[0].name / "eval.json").write_text("{}")
    assert reproduce.restore_runs(archive, fresh) == 0
    assert (fresh / runs[0].name / "eval.json").read_text() == "{}"


def test_legends_cut_long_decimals(reproduce):
    text = "coefficient=one entropy_coef=0.008333333333333333 actor_lr=0.0005 ppo_epochs=5"
    assert reproduce.short_numbers(text) == (
        "coefficient=one entropy_coef=0.008333 actor_lr=0.0005 ppo_epochs=5"
    )
