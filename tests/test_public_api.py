"""Every public name still imports from the dotted path it was documented at, and every public
module has its mirrored test file."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

import symplane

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


def _mirrored_test_file(module: Path, root: Path) -> Path:
    """``tests/`` path of a public module's tests (the rule of docs/contributing.rst)."""
    parts = module.relative_to(root).with_suffix("").parts
    tests = Path(__file__).parent
    if parts[-1] == "__init__":  # a package: tests/<package>/test_<package>.py
        return tests.joinpath(*parts[:-1], f"test_{parts[-2]}.py")
    if len(parts) == 1:  # a root module: tests/test_<module>.py
        return tests / f"test_{parts[0]}.py"
    return tests.joinpath(*parts[:-1], f"test_{parts[-1]}.py")


def test_every_public_module_has_its_mirrored_test_file() -> None:
    root = Path(symplane.__file__).parent
    public = [
        p
        for p in sorted(root.rglob("*.py"))
        if not any(s.startswith("_") for s in p.relative_to(root).with_suffix("").parts[:-1])
        and not (p.stem.startswith("_") and p.stem != "__init__")
        and p != root / "__init__.py"
    ]
    assert len(public) > 30
    missing = [str(_mirrored_test_file(p, root)) for p in public]
    missing = [m for m in missing if not Path(m).is_file()]
    assert missing == [], f"public modules without their test file: {missing}"
