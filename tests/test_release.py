"""What a release needs: one version everywhere, a typed wheel, workflows that can ship it."""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import re
import subprocess
import sys
from pathlib import Path

import pytest

import symplane

ROOT = Path(__file__).resolve().parents[1]
WORKFLOWS = ROOT / ".github" / "workflows"
in_tree = pytest.mark.skipif(
    not (ROOT / "pyproject.toml").is_file(),
    reason="the source tree is absent (tests run against an installed wheel)",
)


def test_installed_version_is_the_package_version():
    assert importlib.metadata.version("symplane") == symplane.__version__


def test_the_package_is_typed():
    assert importlib.resources.files("symplane").joinpath("py.typed").is_file()


@in_tree
def test_docs_release_is_the_package_version():
    # docs/conf.py run as Sphinx runs it, in a separate interpreter (it edits sys.path/environ)
    code = "import runpy, sys; print(runpy.run_path(sys.argv[1])['release'])"
    out = subprocess.run(
        [sys.executable, "-c", code, str(ROOT / "docs" / "conf.py")],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == symplane.__version__


@in_tree
def test_version_has_one_source():
    tomllib = pytest.importorskip("tomllib")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in meta["project"]
    assert meta["tool"]["hatch"]["version"]["path"] == "src/symplane/__init__.py"
    conf = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    assert not re.search(r"^(release|version)\s*=\s*['\"]\d", conf, re.M), "a literal version"


@in_tree
def test_release_workflow_publishes_with_trusted_publishing():
    text = (WORKFLOWS / "release.yml").read_text(encoding="utf-8")
    assert re.search(r"tags:\s*(\[|\n\s*-)\s*[\"']?v\*", text)
    assert "pypa/gh-action-pypi-publish" in text
    assert re.search(r"id-token:\s*write", text)
    assert re.search(r"environment:\s*\n?\s*(name:\s*)?pypi", text)
    assert "twine check" in text
    assert "password" not in text  # trusted publishing: no token


@in_tree
def test_test_workflow_covers_the_supported_pythons_and_systems():
    tomllib = pytest.importorskip("tomllib")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    classified = {
        c.rsplit(" :: ", 1)[1]
        for c in meta["project"]["classifiers"]
        if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)
    }
    text = (WORKFLOWS / "tests.yml").read_text(encoding="utf-8")
    for version in classified:
        assert f'"{version}"' in text, version
    for system in ("ubuntu-latest", "macos-latest", "windows-latest"):
        assert system in text
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    command = re.search(r"^pip install torch.*python -m pytest$", readme, re.M)
    assert command is not None
    assert command.group(0) in text, "the workflow runs the README's test command"


@in_tree
def test_changelog_has_a_section_for_the_package_version():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    version = symplane.__version__
    sections = re.findall(r"^## \[([^\]]+)\]", text, re.M)
    assert sections[0] == "Unreleased", "Keep a Changelog: [Unreleased] comes first"
    if re.fullmatch(r"\d+\.\d+\.\d+", version):  # a release: its section, dated, comes next
        assert sections[1] == version
        assert re.search(rf"^## \[{re.escape(version)}\] - \d{{4}}-\d{{2}}-\d{{2}}$", text, re.M)
        assert re.search(rf"^\[{re.escape(version)}\]: https://", text, re.M), "a link for it"
