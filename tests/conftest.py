"""Shared test configuration: headless rendering defaults, quiet references, and (in the
integration sessions) optional libraries that must be there.

With ``MAMUJOCO_PZ_REQUIRE_OPTIONAL=1`` (set by ``nox -s integrations compat ray reproduce
benchmarl``) a test that would skip because an optional library does not import fails instead,
so a session that lost a library cannot pass by skipping its tests. The fast ``tests`` session
leaves it unset and skips them.
"""

import os
import sys
import warnings

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
# Tests import helpers that live beside them (tests/mamujoco_pz/equivalence.py).
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "mamujoco_pz"))
warnings.filterwarnings("ignore", message=".*AdroitHand.*")

REQUIRE_OPTIONAL = os.environ.get("MAMUJOCO_PZ_REQUIRE_OPTIONAL") == "1"

if REQUIRE_OPTIONAL:
    _importorskip = pytest.importorskip

    def _import_or_fail(modname, *args, **kwargs):
        try:
            return _importorskip(modname, *args, **kwargs)
        except pytest.skip.Exception as exc:
            pytest.fail(
                f"{modname} is required in this session (MAMUJOCO_PZ_REQUIRE_OPTIONAL=1): {exc}",
                pytrace=False,
            )

    pytest.importorskip = _import_or_fail


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """In the integration sessions, a skip that names a missing library is a failure."""
    outcome = yield
    report = outcome.get_result()
    if REQUIRE_OPTIONAL and report.skipped and not hasattr(report, "wasxfail"):
        reason = str(report.longrepr[-1]) if isinstance(report.longrepr, tuple) else ""
        if any(word in reason for word in ("not installed", "not importable", "could not import")):
            report.outcome = "failed"
            report.longrepr = f"optional library missing (MAMUJOCO_PZ_REQUIRE_OPTIONAL=1): {reason}"
