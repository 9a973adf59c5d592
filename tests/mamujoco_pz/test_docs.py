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
