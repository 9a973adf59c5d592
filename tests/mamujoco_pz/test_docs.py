"""The docs' task table is generated from the code (the main job is tested in tests/acppo)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _env():
    env = dict(os.environ)
    src = str(ROOT / "packages" / "mamujoco_pz" / "src")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH")) if p)
    return env


def test_envs_doc_table_is_current():
    result = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "generate_envs_table.py"), "--check"],
        capture_output=True,
        text=True,
        env=_env(),
    )
    assert result.returncode == 0, result.stderr


def test_listing_command_prints_every_task_and_the_docs_table():
    import mamujoco_pz

    def run(*args):
        result = subprocess.run(
            [sys.executable, "-m", "mamujoco_pz", *args], capture_output=True, text=True, env=_env()
        )
        assert result.returncode == 0, result.stderr
        return result.stdout

    listing = run()
    lines = listing.splitlines()
    assert lines[0].split()[:2] == ["task", "id"]
    assert [line.split()[0] for line in lines[1:]] == mamujoco_pz.REGISTERED_IDS
    cheetah = next(line for line in lines if line.startswith("mamujoco_pz/HalfCheetah-6x1-v0"))
    assert cheetah.split()[1:] == [
        "6",
        "9,",
        "9,",
        "8,",
        "9,",
        "9,",
        "8",
        "1",
        "(all)",
        "17",
        "1000",
    ]
    assert run("--ids").split() == mamujoco_pz.REGISTERED_IDS
    doc = (ROOT / "docs" / "envs.md").read_text()
    assert run("--markdown").strip() in doc
    assert "usage: mamujoco-pz" in run("--help")
