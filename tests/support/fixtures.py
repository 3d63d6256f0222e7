"""Fixtures that several test folders use: the shared data folder, the Berlin photos, one torch
thread. ``tests/conftest.py`` imports them, which registers them for every test."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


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
