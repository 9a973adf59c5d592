"""Evaluating a finished run (``acppo-eval`` / ``examples/eval.py``) and recording videos."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("mujoco")

from test_trainer import PYTHONPATH, ROOT, tiny  # noqa: E402

from acppo.evaluation import VideoUnavailable, load_run, record_video  # noqa: E402
from acppo.runs import RunError  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("run")
    Trainer(tiny(2, eval_episodes=3), run_dir).train()
    return run_dir


def test_load_run_reproduces_the_final_evaluation_and_leaves_the_run_alone(finished_run):
    before = {p.name: p.read_bytes() for p in finished_run.iterdir() if p.is_file()}
    trainer = load_run(finished_run)
    assert trainer.iteration == 2
    assert trainer.evaluate(3) == json.loads((finished_run / "eval.json").read_text())
    after = {p.name: p.read_bytes() for p in finished_run.iterdir() if p.is_file()}
    assert after == before


def test_load_run_of_a_directory_without_checkpoint(tmp_path):
    with pytest.raises(RunError, match="config.json does not exist"):
        load_run(tmp_path)


def _eval_script(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": PYTHONPATH, "MUJOCO_GL": "egl"}
    return subprocess.run(
        [sys.executable, str(ROOT / "examples" / "eval.py"), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )


def test_eval_script_prints_the_evaluation(finished_run):
    out = _eval_script(str(finished_run), "--episodes", "3")
    assert out.returncode == 0, out.stderr
    printed = json.loads(out.stdout)
    expected = json.loads((finished_run / "eval.json").read_text())
    assert {k: printed[k] for k in expected} == expected
    assert printed["iteration"] == 2


def test_eval_script_errors_name_the_problem(tmp_path):
    out = _eval_script(str(tmp_path))
    assert out.returncode != 0 and "config.json does not exist" in out.stderr
    out = _eval_script(str(tmp_path), "--episodes", "-1")
    assert out.returncode != 0 and "--episodes" in out.stderr


def test_video_of_the_matrix_game_is_skipped_with_a_reason(tmp_path):
    trainer = Trainer(tiny(1, env="matrix_game"), tmp_path)
    with pytest.raises(VideoUnavailable, match="matrix game has no picture"):
        record_video(trainer, tmp_path / "v.mp4")


def test_mp4_without_imageio_ffmpeg_is_skipped_with_the_install_line(finished_run, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(VideoUnavailable, match="pip install imageio-ffmpeg"):
        record_video(load_run(finished_run), finished_run / "v.mp4")


@pytest.mark.render
def test_record_gif_of_the_trained_policy(finished_run, tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    trainer = load_run(finished_run)
    try:
        message = record_video(trainer, tmp_path / "episode.gif", max_steps=5)
    except VideoUnavailable as err:
        pytest.skip(str(err))
    frames = imageio.mimread(tmp_path / "episode.gif")
    assert len(frames) == 6 and "6 frames" in message  # the reset frame and 5 steps
    assert frames[0].ndim == 3
    # The robot moves: the frames are not all the same picture.
    assert any((f != frames[0]).any() for f in frames[1:])
