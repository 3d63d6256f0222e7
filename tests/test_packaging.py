"""The package as a user meets it: README code, optional dependencies, metadata."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import symplane

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_blocks_run():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has Python examples"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


_NO_TORCH = """
import sys

class _NoTorch:                      # make `import torch` fail, as on a machine without it
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ImportError("No module named 'torch'")
        return None

sys.meta_path.insert(0, _NoTorch())
import numpy as np
import symplane
fit = symplane.fit_reflection([[2.0, 0, 0], [2.0, 1, 0]], [[0.0, 0, 0], [0.0, 1, 0]])
assert fit.plane.isclose(symplane.Plane([1.0, 0, 0], -1.0))
try:
    symplane.Plane([0.0, 0, 1], 0.0).as_torch()
except ImportError as err:
    print(err)
"""


def test_core_works_without_torch_and_says_which_extra_is_missing():
    out = subprocess.run(
        [sys.executable, "-c", _NO_TORCH], capture_output=True, text=True, check=True
    )
    assert "pip install 'symplane[torch]'" in out.stdout


def test_import_is_light():
    code = (
        "import sys, symplane\n"
        "heavy = [m for m in ('torch', 'trimesh', 'cv2', 'pycolmap', 'matplotlib') "
        "if m in sys.modules]\n"
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_version_is_single_sourced():
    tomllib = pytest.importorskip("tomllib")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" in meta["project"]["dynamic"]
    assert re.fullmatch(r"\d+\.\d+\.\d+(\.dev\d+|rc\d+)?", symplane.__version__)
    assert (ROOT / "src" / "symplane" / "py.typed").exists()


def test_public_names_have_documented_shapes_and_examples():
    missing = []
    for name in symplane.__all__:
        obj = getattr(symplane, name)
        if name.startswith("_") or isinstance(obj, (type(symplane), str)):
            continue
        doc = obj.__doc__ or ""
        if "Examples" not in doc:
            missing.append(f"{name}: no Examples")
        if callable(obj) and not isinstance(obj, type) and "Shapes" not in doc:
            missing.append(f"{name}: no Shapes")
    assert not missing, missing


def test_errors_are_symplane_errors_defined_in_one_place():
    """Every ``raise ValueError`` is a :mod:`symplane.errors` class; all classes live there."""
    src = ROOT / "src" / "symplane"
    plain, classes = [], []
    for path in sorted(src.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        rel = path.relative_to(src)
        plain += [
            f"{rel}:{i}"
            for i, line in enumerate(text.splitlines(), 1)
            if "raise ValueError(" in line
        ]
        if path.name != "errors.py":
            classes += [
                f"{rel}: {m}"
                for m in re.findall(r"^class (\w+)\((?:\w+Error|Exception)", text, re.M)
            ]
    assert not plain, plain
    assert not classes, classes


# Exceptions that are not about a bad argument: the operating system's (a missing or existing
# file, a failed write), a missing optional dependency, Python's sequence protocol (iteration
# stops at IndexError) and the command line's own signal and exit handling.
_NOT_ARGUMENT_ERRORS = {
    "FileNotFoundError",
    "FileExistsError",
    "OSError",
    "ImportError",
    "IndexError",
    "KeyboardInterrupt",
    "SystemExit",
}


def test_every_raise_in_the_package_uses_a_symplane_error():
    import ast

    import symplane.errors as errors

    allowed = set(errors.__all__) | _NOT_ARGUMENT_ERRORS
    src = Path(symplane.__file__).parent
    bad = []
    for path in sorted(src.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Raise) or not isinstance(node.exc, ast.Call):
                continue  # bare re-raise, or raising a prepared exception object
            func = node.exc.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            if name[:1].isupper() and name not in allowed:
                bad.append(f"{path.relative_to(src)}:{node.lineno} raises {name}")
    assert bad == [], "\n".join(bad)
