"""The interleaved wall-clock benchmark ``benchmarks/wall_clock.py`` (experiment 4's table).

Timings are never asserted; what is checked is the table's bookkeeping: one row per algorithm,
the reference at exactly 1x, per-step figures consistent with the batch, and final returns joined
from a sweep's summary.csv (only rows of the task and preset without overrides).
"""

from __future__ import annotations

import csv
import importlib.util
import math
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("mujoco")
pytest.importorskip("matplotlib")

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def wall_clock():
    sys.path.insert(0, str(BENCHMARKS))  # wall_clock imports update_scaling beside it
    try:
        spec = importlib.util.spec_from_file_location("wall_clock", BENCHMARKS / "wall_clock.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["wall_clock"] = module  # dataclasses look their module up there
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop("wall_clock", None)
        sys.path.remove(str(BENCHMARKS))


def write_summary(path: Path, rows: list[list[str]]) -> None:
    fields = ["task", "algo", "preset", "overrides", "eval_mean_return"]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(dict(zip(fields, row)) for row in rows)


def table_lines(printed: str) -> list[str]:
    return [line for line in printed.splitlines() if line.startswith("|")]


def test_table_plot_and_redraw(wall_clock, tmp_path, capsys):
    summary = tmp_path / "summary.csv"
    write_summary(
        summary,
        [
            ["Swimmer-2x1", "acppo-ps", "tuned", "", "40"],
            ["Swimmer-2x1", "hatrpo", "tuned", "", "50"],
            # Neither may be joined: another preset, and an override of the grid.
            ["Swimmer-2x1", "hatrpo", "paper", "", "999"],
            ["Swimmer-2x1", "acppo-ps", "tuned", "ppo_epochs=5", "1"],
            # Hopper has no HATRPO return: no point in the plot.
            ["Hopper-3x1", "acppo-ps", "tuned", "", "7"],
        ],
    )
    out, png = tmp_path / "wall.csv", tmp_path / "wall.png"
    rows = wall_clock.main(
        ["--tasks", "Swimmer-2x1", "Hopper-3x1", "--algos", "acppo-ps", "hatrpo", "--quick"]
        + ["--summary", str(summary), "--csv", str(out), "--plot", str(png)]
    )
    assert [(r.task, r.algo) for r in rows] == [
        ("Swimmer-2x1", "acppo-ps"),
        ("Swimmer-2x1", "hatrpo"),
        ("Hopper-3x1", "acppo-ps"),
        ("Hopper-3x1", "hatrpo"),
    ]
    ref, hatrpo = rows[:2]
    assert ref.time_vs_reference == 1.0 and ref.return_vs_reference == 1.0
    assert hatrpo.eval_return == 50.0 and math.isclose(hatrpo.return_vs_reference, 1.25)
    assert rows[2].eval_return == 7.0 and rows[3].eval_return == ""
    for r in rows:
        assert r.batch == 100  # --quick: 2 envs x 50 steps
        assert math.isclose(r.env_steps_per_s, r.batch / r.s_per_iteration)
        assert math.isclose(r.minutes_per_1m_steps, 1e6 / r.env_steps_per_s / 60)
    assert math.isclose(hatrpo.time_vs_reference, hatrpo.s_per_iteration / ref.s_per_iteration)
    # Fig. 3b: ACPPO-PS over HATRPO, one point (Hopper has no HATRPO return).
    [(task, time_ratio, return_ratio)] = wall_clock.efficiency_points(rows, "hatrpo")
    assert task == "Swimmer-2x1" and math.isclose(return_ratio, 0.8)
    assert math.isclose(time_ratio, ref.s_per_iteration / hatrpo.s_per_iteration)
    assert png.stat().st_size > 0
    printed = capsys.readouterr().out
    assert "return vs acppo-ps" in printed

    # The CSV alone redraws the same table and plot, timing nothing.
    png.unlink()
    again = wall_clock.main(["--from-csv", "--csv", str(out), "--plot", str(png)])
    assert again == rows
    assert png.stat().st_size > 0
    redrawn = capsys.readouterr().out
    assert "round" not in redrawn  # nothing timed
    assert len(table_lines(printed)) == 2 + 4  # header, rule, 4 rows
    assert table_lines(redrawn) == table_lines(printed)

    # A later summary's returns join the timings measured before.
    write_summary(
        summary,
        [
            ["Swimmer-2x1", "acppo-ps", "tuned", "", "60"],
            ["Swimmer-2x1", "hatrpo", "tuned", "", "50"],
        ],
    )
    later = wall_clock.main(["--from-csv", "--csv", str(out), "--summary", str(summary)])
    assert [r.s_per_iteration for r in later] == [r.s_per_iteration for r in rows]
    assert [r.eval_return for r in later] == [60.0, 50.0, "", ""]
    assert math.isclose(later[1].return_vs_reference, 50 / 60)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--tasks", "HalfCheetah"], "expected <scenario>-<agent_conf>"),
        (["--algos", "mappo", "mappo"], "--algos has duplicates"),
        (["--from-csv"], "--from-csv needs --csv"),
        (["--rounds", "0"], "--rounds must be >= 1"),
    ],
)
def test_bad_arguments_name_what_is_wrong(wall_clock, argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        wall_clock.main([*argv, "--quick"])
    assert message in str(exc.value) + capsys.readouterr().err
