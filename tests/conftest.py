"""Shared fixtures and Hypothesis profiles.

Profiles: ``ci`` (derandomized, moderate example count; selected when ``CI`` is set), ``dev``
(the default) and ``thorough`` (more examples, for a scheduled run). Select one with
``SYMPLANE_HYPOTHESIS_PROFILE``.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if _SOURCE_TREE:
        return
    skip = pytest.mark.skip(reason="reads the source tree, absent (testing an installed wheel)")
    for item in items:
        if f"{item.path.name}::{item.name}" in _NEEDS_SOURCE_TREE:
            item.add_marker(skip)


def _data_dir() -> Path:
    env = os.environ.get("SYMPLANE_TEST_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """``../shared/data`` (or ``$SYMPLANE_TEST_DATA``); skips the test when it is absent."""
    path = _data_dir()
    if not path.is_dir():
        pytest.skip(f"test data folder {path} is absent")
    return path


@pytest.fixture
def berlin_photos(data_dir: Path, tmp_path: Path) -> Path:
    """The Berlin photos copied to a temporary folder (SfM writes beside them, never in data).

    Copied, not linked: symplane reads nothing outside the folder it is given, and a link to
    ``data/`` leads outside it.
    """
    pytest.importorskip("pycolmap")
    src = data_dir / "berlin"
    if not src.is_dir():
        pytest.skip(f"{src} is absent")
    folder = tmp_path / "berlin"
    folder.mkdir()
    for p in sorted(src.glob("*.jpg")):
        shutil.copyfile(p, folder / p.name)
    return folder


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """Run a test with one torch thread: faster on tiny tensors, immune to CPU contention."""
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def pytest_addoption(parser: pytest.Parser) -> None:
    # Registered here too so that `pytest tests --fuzz-examples N` works (pytest reads options
    # only from the conftest files of the initial paths); tests/fuzz/conftest.py tolerates it.
    parser.addoption(
        "--fuzz-examples",
        type=int,
        default=None,
        help="Hypothesis examples per fuzz case (tests/fuzz; also SYMPLANE_FUZZ_EXAMPLES)",
    )
