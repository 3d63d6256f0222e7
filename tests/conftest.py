"""Hypothesis profiles, hooks, and the shared fixtures of ``support/fixtures.py``.

Profiles: ``ci`` (derandomized, moderate example count; selected when ``CI`` is set), ``dev``
(the default) and ``thorough`` (more examples, for a scheduled run). Select one with
``SYMPLANE_HYPOTHESIS_PROFILE``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from support.fixtures import berlin_photos, data_dir, one_torch_thread

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=40)
settings.register_profile("thorough", deadline=None, max_examples=500)
settings.load_profile(
    os.environ.get("SYMPLANE_HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev")
)

ROOT = Path(__file__).resolve().parents[1]
# tools/test_wheel.sh runs these tests outside the checkout, against the installed wheel. The
# tests that read the source tree itself (pyproject.toml, src/) are skipped there.
_SOURCE_TREE = (ROOT / "src" / "symplane").is_dir()
_NEEDS_SOURCE_TREE = {
    "test_packaging.py::test_version_is_single_sourced",
    "test_packaging.py::test_errors_are_symplane_errors_defined_in_one_place",
}


__all__ = ["berlin_photos", "data_dir", "one_torch_thread"]  # fixtures, for every test


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if _SOURCE_TREE:
        return
    skip = pytest.mark.skip(reason="reads the source tree, absent (testing an installed wheel)")
    for item in items:
        if f"{item.path.name}::{item.name}" in _NEEDS_SOURCE_TREE:
            item.add_marker(skip)


def pytest_addoption(parser: pytest.Parser) -> None:
    # Registered here too so that `pytest tests --fuzz-examples N` works (pytest reads options
    # only from the conftest files of the initial paths); tests/fuzz/conftest.py tolerates it.
    parser.addoption(
        "--fuzz-examples",
        type=int,
        default=None,
        help="Hypothesis examples per fuzz case (tests/fuzz; also SYMPLANE_FUZZ_EXAMPLES)",
    )
