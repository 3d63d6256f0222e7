"""The lock files: every tool and dependency CI installs is pinned, inside the package's ranges."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

packaging = pytest.importorskip("packaging.requirements")
from packaging.markers import Marker  # noqa: E402
from packaging.requirements import Requirement  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LOCKS = ROOT / "requirements"
PYTHONS = ("3.10", "3.11", "3.12", "3.13")
pytestmark = pytest.mark.skipif(
    not (ROOT / "pyproject.toml").is_file(),
    reason="the source tree is absent (tests run against an installed wheel)",
)


def canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(job: str, python: str) -> dict[str, str]:
    """``{name: version}`` of ``requirements/JOB.txt`` for one Python."""
    env = {"python_version": python, "python_full_version": f"{python}.0"}
    found: dict[str, str] = {}
    for line in (LOCKS / f"{job}.txt").read_text(encoding="utf-8").splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        req = Requirement(line)
        spec = list(req.specifier)
        assert [x.operator for x in spec] == ["=="], f"{job}.txt: not a pin: {line}"
        if req.marker is None or req.marker.evaluate(env):
            assert canon(req.name) not in found, f"{job}.txt: {req.name} twice for {python}"
            found[canon(req.name)] = spec[0].version
    return found


def project() -> dict:
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


#: What CI runs: every one of these must be pinned in the dev lock (issue: pin every tool).
TOOLS = [
    *("ruff", "mypy", "sphinx", "numpydoc", "sphinx-gallery", "pydata-sphinx-theme"),
    *("pytest", "hypothesis", "twine", "build", "hatchling", "check-jsonschema"),
    *("numpy", "scipy", "scikit-learn", "threadpoolctl", "trimesh", "opencv-python-headless"),
    *("pycolmap", "dask", "distributed", "matplotlib", "torch", "pip"),
]


@pytest.mark.parametrize("python", PYTHONS)
def test_every_tool_ci_runs_is_pinned(python: str) -> None:
    dev = pins("dev", python)
    assert [t for t in TOOLS if t not in dev] == []
    assert dev["torch"] == "2.13.0"


@pytest.mark.parametrize("python", PYTHONS)
@pytest.mark.parametrize("job", ["dev", "test", "quickstart", "docs", "build"])
def test_each_job_agrees_with_the_dev_lock(job: str, python: str) -> None:
    dev, these = pins("dev", python), pins(job, python)
    assert {n: v for n, v in these.items() if dev.get(n) != v} == {}


@pytest.mark.parametrize("python", PYTHONS)
def test_the_pins_lie_inside_the_package_ranges(python: str) -> None:
    meta = project()
    env = {"python_version": python, "python_full_version": f"{python}.0", "extra": ""}
    dev = pins("dev", python)
    reqs = list(meta["dependencies"])
    reqs += [r for group in meta["optional-dependencies"].values() for r in group]
    checked = 0
    for text in reqs:
        req = Requirement(text)
        if canon(req.name) == "symplane":
            continue  # an extra that names other extras
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        name = canon(req.name)
        assert name in dev, f"{req.name} is a requirement but not locked for {python}"
        assert req.specifier.contains(dev[name], prereleases=True), (
            f"{name}=={dev[name]} is outside {req.name}{req.specifier}"
        )
        checked += 1
    assert checked > 20


def test_the_package_requirements_stay_ranges() -> None:
    meta = project()
    reqs = list(meta["dependencies"])
    reqs += [r for group in meta["optional-dependencies"].values() for r in group]
    pinned = [r for r in reqs if any(s.operator in ("==", "===") for s in Requirement(r).specifier)]
    assert pinned == []


def test_ci_and_the_readme_install_with_the_locks() -> None:
    run = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert 'locks="$PWD/requirements"' in run
    assert '-c "$locks/dev.txt"' in run
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for job in ("quickstart", "test"):
        block = re.search(rf"<!-- ci: {job} -->\s*```bash\n(.*?)\n```", readme, re.S)
        assert block is not None, f"the README marks its {job} command for CI"
        assert f"-c requirements/{job}.txt" in block.group(1)
    wheel = (ROOT / "tools" / "test_wheel.sh").read_text(encoding="utf-8")
    assert '-c "$locks/test.txt"' in wheel


def test_markers_name_only_the_matrix_pythons() -> None:
    for lock in LOCKS.glob("*.txt"):
        for line in lock.read_text(encoding="utf-8").splitlines():
            if ";" in line and not line.startswith("#"):
                marker = Marker(line.split(";", 1)[1])
                assert any(marker.evaluate({"python_version": p}) for p in PYTHONS), line
