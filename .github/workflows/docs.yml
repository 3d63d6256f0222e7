name: docs

on:
  push:
    branches: [main]
  pull_request:

permissions:
  contents: read

concurrency:
  group: docs-${{ github.ref }}
  cancel-in-progress: true

jobs:
  docs:
    runs-on: ubuntu-latest
    env:
      MPLBACKEND: Agg
      PIP_DISABLE_PIP_VERSION_CHECK: "1"
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: requirements/docs.txt
      - name: Install (CPU torch first)
        run: |
          python -m pip install -c requirements/docs.txt --upgrade pip
          python -m pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
          python -m pip install -c requirements/docs.txt -e ".[docs,plot,torch,annotate,colmap,dask]"
      - name: Build the docs (warnings are errors; the gallery runs)
        run: python -m sphinx -W --keep-going -q -b html docs docs/_build/html
      - name: Check the rendered pages
        run: python docs/check_rendered.py docs/_build/html
      - uses: actions/upload-artifact@v4
        with:
          name: html
          path: docs/_build/html
          retention-days: 14
