name: latest

# The newest releases that pyproject.toml allows, with no lock files (.ci/latest): a weekly
# report of what a new release of a dependency or tool breaks, before the locks move to it.
on:
  schedule:
    - cron: "17 5 * * 1"
  workflow_dispatch:

permissions:
  contents: read

jobs:
  latest:
    name: Python ${{ matrix.python }}, newest releases
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        python: ["3.11", "3.13"]
    env:
      SYMPLANE_LATEST_TORCH: torch --index-url https://download.pytorch.org/whl/cpu
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - name: Every check on the newest releases, and what moved against the lock
        run: bash .ci/latest
