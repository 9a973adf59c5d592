"""The declared dependency floors and ``constraints-lowest.txt`` (what ``nox -s lowest``
installs to run the fast tests on them) name the same versions."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from packaging.version import Version

tomllib = pytest.importorskip("tomllib")

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mamujoco_pz", "acppo")
# torch: the lowest session installs the CPU build 2.13.0, not the declared floor (2.2).
# gymnasium-robotics (test extra, pinned) needs gymnasium>=1.2: not installed on the floors.
NOT_ON_THE_FLOORS = {"torch", "gymnasium-robotics"}


def lowest_pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints-lowest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[name.lower()] = version
    return pins


def declared() -> list[tuple[str, str, str]]:
    """``(package, name, specifier)`` of every runtime and test requirement on PyPI."""
    out = []
    for package in PACKAGES:
        project = tomllib.loads((ROOT / "packages" / package / "pyproject.toml").read_text())
        requirements = [
            *project["project"]["dependencies"],
            *project["project"].get("optional-dependencies", {}).get("test", []),
        ]
        for requirement in requirements:
            match = re.fullmatch(r"([A-Za-z0-9_.-]+)(\[[^\]]*\])?\s*(.*)", requirement.strip())
            name, spec = match[1].lower().replace("_", "-"), match[3]
            if name not in PACKAGES and name.replace("-", "_") not in PACKAGES:
                out.append((package, name, spec))
    return out


def test_every_floor_is_pinned_in_constraints_lowest():
    pins = lowest_pins()
    for package, name, spec in declared():
        if name in NOT_ON_THE_FLOORS:
            continue
        floor = re.fullmatch(r"(>=|==)\s*([0-9][^,\s]*)", spec)
        assert floor, f"{package}: {name} {spec!r} has no single lower bound"
        pinned = pins.get(name)
        assert pinned is not None, f"{package}: {name}{spec} is not in constraints-lowest.txt"
        assert Version(pinned) == Version(floor[2]), f"{package}: {name}{spec}, lowest {pinned}"


def test_constraints_lowest_pins_only_declared_requirements():
    names = {name for _, name, _ in declared()}
    assert set(lowest_pins()) <= names
