"""The command surface: `nox` runs lint and the fast tests; `nox -s slow` the long ones.

PyTorch is installed from the local CPU build first (see README) so nothing pulls a CUDA build.
"""

from __future__ import annotations

import nox

nox.options.sessions = ["lint", "tests"]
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
    """The fast test suite (everything not marked slow)."""
    install(session)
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


@nox.session
def compat(session: nox.Session) -> None:
    """SuperSuit, TorchRL, RLlib, Tianshou and mamujoco_v1 user code on our envs (tests/compat)."""
    install(session)
    session.install(TORCH, *COMPAT)
    session.run("pytest", "tests/compat", *session.posargs)


@nox.session
def reproduce(session: nox.Session) -> None:
    """The sweep runner benchmarks/reproduce.py on its tiny grid with a local Ray instance."""
    install(session)
    # Pinned like the compat session's ray (installed with TORCH, so pip fails rather than swap
    # torch); usage statistics off: nothing is sent anywhere.
    session.install(TORCH, "ray[default]==2.60.0")
    session.run(
        "pytest",
        "tests/acppo/test_reproduce.py",
        *session.posargs,
        env={"RAY_USAGE_STATS_ENABLED": "0"},
    )


@nox.session
def ray(session: nox.Session) -> None:
    """Rollouts on Ray actors (--workers N): tests/acppo/test_distributed.py on a local Ray."""
    install(session)
    # The acppo package's `ray` extra (ray[default]==2.60.0), installed with TORCH so pip fails
    # rather than swap torch; usage statistics off: nothing is sent anywhere.
    session.install(TORCH, "-e", "packages/acppo[ray]")
    session.run(
        "pytest",
        "tests/acppo/test_distributed.py",
        *session.posargs,
        env={"RAY_USAGE_STATS_ENABLED": "0"},
    )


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
