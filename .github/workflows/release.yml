name: release

on:
  push:
    tags: ["v*"]

permissions:
  contents: read

jobs:
  build:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build the sdist and the wheel
        run: |
          python -m pip install -c requirements/build.txt --upgrade pip
          python -m pip install -c requirements/build.txt build twine
          PIP_BUILD_CONSTRAINT=requirements/build.txt python -m build --sdist --wheel --outdir dist .
          twine check --strict dist/*
      - name: The tag is the package's version
        run: |
          version=$(unzip -p dist/symplane-*.whl '*.dist-info/METADATA' | sed -n 's/^Version: //p')
          test "v$version" = "$GITHUB_REF_NAME" || { echo "tag $GITHUB_REF_NAME, version $version"; exit 1; }
      - uses: actions/upload-artifact@v4
        with:
          name: dist
          path: dist/

  test-wheel:
    needs: build
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - uses: actions/download-artifact@v4
        with:
          name: dist
          path: dist/
      - name: Test the wheel outside the checkout
        env:
          MPLBACKEND: Agg
          TORCH_INDEX_URL: https://download.pytorch.org/whl/cpu
        run: bash tools/test_wheel.sh dist

  publish:
    needs: [build, test-wheel]
    runs-on: ubuntu-latest
    environment:
      name: pypi
      url: https://pypi.org/project/symplane/
    permissions:
      id-token: write  # PyPI trusted publishing: no token is stored
    steps:
      - uses: actions/download-artifact@v4
        with:
          name: dist
          path: dist/
      - uses: pypa/gh-action-pypi-publish@release/v1
