"""The command surface: `nox` runs what CI runs (lint, the fast tests, every integration, the
wheels and the dependency floors); `nox -s slow` the long tests.

PyTorch is installed from the local CPU build first (see README) so nothing pulls a CUDA build.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

import nox

# CI (.ci/run) runs exactly these, in this order.
nox.options.sessions = ["lint", "tests", "integrations", "benchmarl", "package", "lowest"]
nox.options.default_venv_backend = "venv"
nox.options.reuse_existing_virtualenvs = True

PACKAGES = ["-e", "packages/mamujoco_pz[test]", "-e", "packages/acppo"]
# The CPU build of PyTorch, pinned and installed first: an unpinned torch (as the acppo
# package's `torch>=2.2` floor would otherwise pull) downloads a multi-GB CUDA build.
TORCH = "torch==2.13.0"


def install(session: nox.Session) -> None:
    session.install(TORCH)
    session.install(*PACKAGES)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff check and format check over the whole tree."""
    session.install("ruff==0.17.7")  # pinned: formatting rules change between releases
    session.run("ruff", "check", ".")
    session.run("ruff", "format", "--check", ".")


@nox.session
def tests(session: nox.Session) -> None:
    """The fast test suite (everything not marked slow), on the versions of constraints.txt:
    tests/acppo/test_digests.py pins training results for exactly those."""
    pinned = ["-c", "constraints.txt"]
    session.install(*pinned, TORCH)
    session.install(*pinned, *PACKAGES)
    session.run("pytest", "-m", "not slow", "-n", "2", *session.posargs)


@nox.session
def slow(session: nox.Session) -> None:
    """Long equivalence runs and learning tests."""
    install(session)
    session.run("pytest", "-m", "slow", *session.posargs)


@nox.session
def bench(session: nox.Session) -> None:
    """Environment throughput benchmark (prints a table; asserts nothing)."""
    install(session)
    session.run("python", "benchmarks/env_throughput.py", *session.posargs)


# Third-party MARL libraries that must consume our envs unpatched (tests/compat), pinned to the
# latest releases that install on Python 3.11 beside torch 2.13 CPU (installed with TORCH, so pip
# fails rather than swap torch). ray[rllib] pins gymnasium==1.2.2; our envs run on it.
COMPAT = [
    "supersuit==3.11.0",
    "torchrl==0.14.1",  # brings tensordict 0.14.x
    "tianshou==2.0.1",
    "ray[rllib]==2.60.0",
]
# The Ray rollout workers and the sweep runner: the acppo package's `ray` extra
# (ray[default]==2.60.0, the same Ray as COMPAT's).
RAY = ["-e", "packages/acppo[ray]"]
# In the integration sessions an optional library that does not import fails its tests instead
# of skipping them (tests/conftest.py); Ray's usage statistics are off: nothing is sent anywhere.
INTEGRATION_ENV = {"MAMUJOCO_PZ_REQUIRE_OPTIONAL": "1", "RAY_USAGE_STATS_ENABLED": "0"}
# BenchMARL 1.5.2 caps torchrl below 0.12, so it gets a venv of its own (the `benchmarl` extra).
BENCHMARL_TEST = "tests/compat/test_benchmarl.py"


def run_compat(session: nox.Session) -> None:
    session.run(
        "pytest",
        "tests/compat",
        f"--ignore={BENCHMARL_TEST}",
        *session.posargs,
        env=INTEGRATION_ENV,
    )


def run_ray(session: nox.Session) -> None:
    session.run("pytest", "tests/acppo/test_distributed.py", *session.posargs, env=INTEGRATION_ENV)


def run_reproduce(session: nox.Session) -> None:
    session.run("pytest", "tests/acppo/test_reproduce.py", *session.posargs, env=INTEGRATION_ENV)


@nox.session
def integrations(session: nox.Session) -> None:
    """compat, ray and reproduce in one venv (what CI runs; the pins are the same)."""
    install(session)
    session.install(TORCH, *COMPAT, *RAY)
    run_compat(session)
    run_ray(session)
    run_reproduce(session)


@nox.session
def compat(session: nox.Session) -> None:
    """SuperSuit, TorchRL, RLlib, Tianshou and mamujoco_v1 user code on our envs (tests/compat)."""
    install(session)
    session.install(TORCH, *COMPAT)
    run_compat(session)


@nox.session
def reproduce(session: nox.Session) -> None:
    """The sweep runner benchmarks/reproduce.py on its tiny grid with a local Ray instance."""
    install(session)
    session.install(TORCH, *RAY)
    run_reproduce(session)


@nox.session
def ray(session: nox.Session) -> None:
    """Rollouts on Ray actors (--workers N): tests/acppo/test_distributed.py on a local Ray."""
    install(session)
    session.install(TORCH, *RAY)
    run_ray(session)


@nox.session
def benchmarl(session: nox.Session) -> None:
    """BenchMARL's MAPPO on our envs (mamujoco_pz.benchmarl_task; tests/compat/test_benchmarl.py)."""
    session.install(TORCH)
    # benchmarl==1.5.2 with torchrl==0.11.1 (its newest allowed), installed with TORCH.
    session.install(TORCH, "-e", "packages/mamujoco_pz[test,benchmarl]")
    session.run("pytest", BENCHMARL_TEST, *session.posargs, env=INTEGRATION_ENV)


WHEEL_PACKAGES = {"mamujoco_pz": "packages/mamujoco_pz", "acppo": "packages/acppo"}


def check_wheel_contents(session: nox.Session, wheel: Path, name: str, source: str) -> None:
    """Every file of the package's source tree (modules and any data) is in the wheel."""
    src = Path(source) / "src"
    expected = {
        p.relative_to(src).as_posix()
        for p in (src / name).rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    missing = sorted(expected - names)
    if missing:
        session.error(f"{wheel.name} lacks {missing}")
    session.log(f"{wheel.name}: all {len(expected)} files of src/{name}")


@nox.session
def package(session: nox.Session) -> None:
    """Build sdists and wheels, check them, install the wheels in a clean venv and smoke-test
    them from outside the source tree (tests/package/smoke.py)."""
    session.install("build==1.6.1", "twine==7.0.0")
    tmp = Path(session.create_tmp()).resolve()
    dist = tmp / "dist"
    shutil.rmtree(dist, ignore_errors=True)
    for name, source in WHEEL_PACKAGES.items():
        session.run("python", "-m", "build", "--outdir", str(dist), source)
        (wheel,) = dist.glob(f"{name}-*.whl")
        check_wheel_contents(session, wheel, name, source)
    session.run("twine", "check", "--strict", *sorted(str(p) for p in dist.iterdir()))
    venv = tmp / "clean-venv"
    shutil.rmtree(venv, ignore_errors=True)
    session.run(sys.executable, "-m", "venv", str(venv), external=True)
    python = str(venv / "bin" / "python")
    wheels = sorted(str(p) for p in dist.glob("*.whl"))
    session.run(python, "-m", "pip", "install", "--quiet", TORCH, external=True)
    session.run(python, "-m", "pip", "install", "--quiet", TORCH, *wheels, external=True)
    smoke = str(Path("tests/package/smoke.py").resolve())
    # Outside the repository (nox points TMPDIR into .nox): nothing there imports from the sources.
    with tempfile.TemporaryDirectory(prefix="wheel-smoke-", dir="/tmp") as outside:
        session.chdir(outside)
        session.run(python, smoke, external=True)


@nox.session
def lowest(session: nox.Session) -> None:
    """The fast tests on the declared lower bounds of both packages (constraints-lowest.txt,
    kept equal to the pyproject floors by tests/test_dependency_floors.py; torch is the CPU
    2.13.0). gymnasium-robotics needs a newer gymnasium, so its comparisons skip here."""
    floors = ["-c", "constraints-lowest.txt"]
    session.install(*floors, TORCH)
    session.install(*floors, "-e", "packages/mamujoco_pz", "-e", "packages/acppo")
    session.install(*floors, "pytest", "pytest-xdist", "supersuit", "mpe2")
    # The digests are pinned for the versions of constraints.txt, not for these.
    ignore = ["--ignore", "tests/acppo/test_digests.py"]
    session.run("pytest", "-m", "not slow", "-n", "2", *ignore, *session.posargs)
