"""benchmarks/alpha_diagnostics.py: the coefficient's diagnostics of a sweep, per reading."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "alpha_diagnostics.py"
KEYS = (
    "charts/alpha_low_fraction",
    "charts/alpha_high_fraction",
    "charts/alpha_interior_fraction",
    "charts/delta_same_sign_fraction",
    "charts/advantage_explained_variance",
)


@pytest.fixture(scope="module")
def diagnostics():
    spec = importlib.util.spec_from_file_location("alpha_diagnostics", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fake_run(root: Path, name: str, overrides: dict, values: list[float], algo="acppo-ps"):
    d = root / name
    d.mkdir(parents=True)
    meta = {"task": "HalfCheetah-6x1", "algo": algo, "overrides": overrides, "seed": 1}
    (d / "run.json").write_text(json.dumps(meta))
    with (d / "metrics.csv").open("w", newline="") as f:
        keys = KEYS if algo.startswith("acppo") else ()
        writer = csv.DictWriter(f, fieldnames=["iteration", "global_step", *keys])
        writer.writeheader()
        for i, v in enumerate(values, 1):
            writer.writerow({"iteration": i, "global_step": 100 * i, **{k: v for k in keys}})


def test_table_averages_iterations_then_seeds_and_skips_runs_without_diagnostics(
    diagnostics, tmp_path
):
    fake_run(tmp_path, "a-s1", {"coefficient": "one"}, [0.0, 1.0])
    fake_run(tmp_path, "a-s2", {"coefficient": "one"}, [1.0, 1.0])
    fake_run(tmp_path, "b-s1", {}, [0.25, 0.25])
    fake_run(tmp_path, "ippo-s1", {}, [0.5], algo="ippo")
    out = tmp_path / "out"
    assert diagnostics.main(["--root", str(tmp_path), "--out", str(out)]) == 0
    with (out / "diagnostics.csv").open() as f:
        rows = {r["overrides"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"coefficient=one", ""}  # the IPPO run has no diagnostics
    assert rows["coefficient=one"]["seeds"] == "2"
    assert float(rows["coefficient=one"][KEYS[0]]) == pytest.approx((0.5 + 1.0) / 2)
    assert float(rows[""][KEYS[3]]) == pytest.approx(0.25)
    png = out / "diagnostics-HalfCheetah-6x1.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_runs_is_a_message_not_a_traceback(diagnostics, tmp_path, capsys):
    assert diagnostics.main(["--root", str(tmp_path), "--out", str(tmp_path / "o")]) == 1
    assert "no ACPPO run with diagnostics" in capsys.readouterr().out
