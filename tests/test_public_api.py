"""Every public name still imports from the dotted path it was documented at."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

LISTED = [
    tuple(line.split())
    for line in (Path(__file__).with_name("public_api.txt")).read_text().splitlines()
    if line and not line.startswith("#")
]


@pytest.mark.parametrize(("module", "name"), LISTED, ids=[f"{m}:{n}" for m, n in LISTED])
def test_public_name_imports_from_its_path(module: str, name: str) -> None:
    if module.startswith("symplane.torch"):
        pytest.importorskip("torch")
    mod = importlib.import_module(module)
    assert hasattr(mod, name), f"from {module} import {name} no longer works"


def test_every_all_name_is_defined() -> None:
    for module in sorted({m for m, _ in LISTED}):
        if module.startswith("symplane.torch"):
            pytest.importorskip("torch")
        mod = importlib.import_module(module)
        assert [n for n in getattr(mod, "__all__", ()) if not hasattr(mod, n)] == [], module
