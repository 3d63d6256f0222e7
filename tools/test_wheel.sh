#!/usr/bin/env bash
# Test the built wheel as a user gets it: a fresh virtual environment outside the checkout, the
# CPU build of torch first, then the wheel with its test extras, and the test suite copied to a
# temporary folder, so that `import symplane` can only find the installed wheel.
#
#   bash tools/test_wheel.sh [DIST_DIR]      (default: dist; called by .ci/run after the build)
#
# TORCH_INDEX_URL, when set, is the index the torch wheel comes from (the release workflow sets
# the PyTorch CPU index on Linux, where PyPI's torch is a multi-GB CUDA build).
# SYMPLANE_TEST_DATA, when set, is the real-data folder; default: ../shared/data beside the
# checkout, as the tests look for it in the tree.
# SYMPLANE_LOCKS, when set, is the folder of the lock files (default: requirements/ of this
# checkout): pip, the wheel's dependencies and its test extras install at their locked versions.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
dist=$(cd "${1:-dist}" && pwd)
shopt -s nullglob
wheels=("$dist"/symplane-*.whl)
if [ "${#wheels[@]}" -ne 1 ]; then
  echo "test_wheel: expected one symplane wheel in $dist, found ${#wheels[@]}" >&2
  exit 2
fi
work=$(mktemp -d "${TMPDIR:-/tmp}/symplane-wheel-XXXXXX")
trap 'rm -rf "$work"' EXIT

locks=$(cd "${SYMPLANE_LOCKS:-$repo/requirements}" && pwd)

python3 -m venv "$work/venv"
# shellcheck disable=SC1091
. "$work/venv/bin/activate"
python -m pip install -q -c "$locks/dev.txt" --upgrade pip
python -m pip install -q torch==2.13.0 ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"}
python -m pip install -q -c "$locks/test.txt" "${wheels[0]}[test,torch,annotate,colmap,dask]"

# The tests and the README (its Python blocks are tests), nothing else of the checkout.
mkdir "$work/run"
cp -R "$repo/tests" "$work/run/tests"
cp "$repo/README.md" "$work/run/"
# pyproject's pytest settings, less what needs the source tree: the doctests of src/ (they run
# in the tree's own test run) and its testpaths.
python - "$repo/pyproject.toml" "$work/run/pytest.ini" <<'EOF'
import sys, tomllib
opts = tomllib.load(open(sys.argv[1], "rb"))["tool"]["pytest"]["ini_options"]
addopts = " ".join(a for a in opts["addopts"].split() if a != "--doctest-modules")
lines = ["[pytest]", "testpaths = tests", f"addopts = {addopts}"]
for key in ("pythonpath", "doctest_optionflags", "markers", "filterwarnings"):
    lines.append(f"{key} =")
    lines += [f"    {v}" for v in opts.get(key, [])]
open(sys.argv[2], "w").write("\n".join(lines) + "\n")
EOF

cd "$work/run"
python - "$work/venv" <<'EOF'
import sys, sysconfig
from pathlib import Path
import symplane
where = Path(symplane.__file__).resolve()
site = Path(sysconfig.get_paths()["purelib"]).resolve()
print("symplane", symplane.__version__, "from", where)
assert Path(sys.argv[1]).resolve() in where.parents and site in where.parents, (
    f"symplane was imported from {where}, not from the wheel in {site}"
)
EOF
export SYMPLANE_TEST_DATA="${SYMPLANE_TEST_DATA:-$repo/../shared/data}"
# The fuzz suite (tests/fuzz) is left out here: it tests the same code as the tree's run, which
# runs it, and would double this step's time without testing the packaging.
python -m pytest -p no:cacheprovider --ignore=tests/fuzz
