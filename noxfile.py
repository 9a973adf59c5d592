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
