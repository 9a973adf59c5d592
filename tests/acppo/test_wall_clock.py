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


def test_table_and_returns_from_summary(wall_clock, tmp_path, capsys):
    summary = tmp_path / "summary.csv"
    fields = ["task", "algo", "preset", "overrides", "eval_mean_return"]
    with summary.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerow(dict(zip(fields, ["Swimmer-2x1", "acppo-ps", "tuned", "", "40"])))
        writer.writerow(dict(zip(fields, ["Swimmer-2x1", "mappo", "tuned", "", "30"])))
        # Neither may be joined: another preset, and an override of the grid.
        writer.writerow(dict(zip(fields, ["Swimmer-2x1", "mappo", "paper", "", "999"])))
        writer.writerow(
            dict(zip(fields, ["Swimmer-2x1", "acppo-ps", "tuned", "ppo_epochs=5", "1"]))
        )
    out = tmp_path / "wall.csv"
    rows = wall_clock.main(
        ["--task", "Swimmer-2x1", "--algos", "acppo-ps", "mappo", "--quick"]
        + ["--summary", str(summary), "--csv", str(out)]
    )
    assert [r.algo for r in rows] == ["acppo-ps", "mappo"]
    ref, mappo = rows
    assert ref.time_vs_reference == 1.0 and ref.return_vs_reference == 1.0
    assert mappo.eval_return == 30.0 and math.isclose(mappo.return_vs_reference, 0.75)
    for r in rows:
        assert r.batch == 100  # --quick: 2 envs x 50 steps
        assert math.isclose(r.env_steps_per_s, r.batch / r.s_per_iteration)
        assert math.isclose(r.minutes_per_1m_steps, 1e6 / r.env_steps_per_s / 60)
    assert math.isclose(
        mappo.time_vs_reference, (mappo.s_per_iteration / ref.s_per_iteration)
    )  # same batch
    with out.open(newline="") as f:
        assert [row["algo"] for row in csv.DictReader(f)] == ["acppo-ps", "mappo"]
    assert "return vs acppo-ps" in capsys.readouterr().out


def test_bad_task_names_the_expected_form(wall_clock):
    with pytest.raises(SystemExit, match="expected <scenario>-<agent_conf>"):
        wall_clock.main(["--task", "HalfCheetah", "--quick"])
