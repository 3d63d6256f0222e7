"""Options, torch threads and the failure report of the fuzz suite.

``--fuzz-examples N`` (only when ``tests/fuzz`` is on the command line: pytest reads
``pytest_addoption`` from initial conftests only) or ``SYMPLANE_FUZZ_EXAMPLES=N`` set the
Hypothesis examples per fuzz case (default 2). ``SYMPLANE_FUZZ_REPORT=path`` writes, at the end of
the session, the counts per fault category and every failing (function, argument, fault) with its
outcome, grouped by function.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import pytest

from . import registry
from .faults import CATEGORIES


def pytest_addoption(parser: pytest.Parser) -> None:
    with contextlib.suppress(ValueError):  # already registered (e.g. by tests/conftest.py)
        parser.addoption(
            "--fuzz-examples",
            type=int,
            default=None,
            help="Hypothesis examples per fuzz case (also SYMPLANE_FUZZ_EXAMPLES; default 2)",
        )


def pytest_configure(config: pytest.Config) -> None:
    n = config.getoption("--fuzz-examples", default=None)
    if n is not None:
        # read by test_fuzz_api at import, which happens after this hook
        os.environ["SYMPLANE_FUZZ_EXAMPLES"] = str(n)


@pytest.fixture(scope="session", autouse=True)
def _one_torch_thread() -> Iterator[None]:
    """Tiny tensors run faster on one thread, and two cores are shared with other work."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session", autouse=True)
def _fuzz_report() -> Iterator[None]:
    yield
    path = os.environ.get("SYMPLANE_FUZZ_REPORT")
    if path and registry.OUTCOMES:
        Path(path).write_text(report(list(registry.OUTCOMES.values())))


def report(outcomes: list[registry.Outcome]) -> str:
    """The Markdown failure report: counts per category, then failures grouped by function."""
    examples = os.environ.get("SYMPLANE_FUZZ_EXAMPLES", "2")
    lines = [
        "# symplane fuzz failures",
        "",
        f"`pytest tests/fuzz` with {examples} Hypothesis example(s) per case; a combination is "
        "one (function, argument, fault). Handled cleanly: every example gave a result "
        "(finite for finite input) or a SymplaneError naming the argument (rules in "
        "tests/fuzz/test_fuzz_api.py).",
        "",
        "| category | combinations tried | handled cleanly | failing | calls |",
        "|---|---|---|---|---|",
    ]
    total = [0, 0, 0, 0]
    for cat in CATEGORIES:
        rows = [o for o in outcomes if o.category == cat]
        bad = sum(o.failure is not None for o in rows)
        calls = sum(o.calls for o in rows)
        lines.append(f"| {cat} | {len(rows)} | {len(rows) - bad} | {bad} | {calls} |")
        for i, v in enumerate((len(rows), len(rows) - bad, bad, calls)):
            total[i] += v
    lines.append(f"| **total** | {total[0]} | {total[1]} | {total[2]} | {total[3]} |")
    functions = {o.function for o in outcomes}
    failing = {o.function for o in outcomes if o.failure is not None}
    skipped = sorted(
        f"{e.name} (needs {', '.join(e.missing())})" for e in registry.ENTRIES if e.missing()
    )
    lines += [
        "",
        f"Functions fuzzed: {len(functions)}; with at least one failure: {len(failing)}.",
        f"Skipped (optional dependency missing): {', '.join(skipped) or 'none'}.",
        "Calls count every example, including Hypothesis's replay of a failing one.",
        "",
        "Format: `function | argument | fault | outcome`.",
    ]
    kinds: dict[str, int] = defaultdict(int)
    for o in outcomes:
        if o.failure is not None:
            kinds[_outcome_kind(o.failure)] += 1
    lines += ["", "| outcome of the failing combinations | count |", "|---|---|"]
    lines += [f"| {k} | {n} |" for k, n in sorted(kinds.items(), key=lambda kv: -kv[1])]
    grouped: dict[str, list[registry.Outcome]] = defaultdict(list)
    for o in outcomes:
        if o.failure is not None:
            grouped[o.function].append(o)
    for function in sorted(grouped):
        rows = grouped[function]
        lines += ["", f"## {function} ({len(rows)} failing)", ""]
        seen = set()
        for o in rows:
            line = f"{o.function} | {o.argument} | {o.fault} | {o.failure}"
            if line not in seen:
                seen.add(line)
                lines.append(line)
    return "\n".join(lines) + "\n"


def _outcome_kind(failure: str) -> str:
    """``TypeError``, ``ShapeError (does not name the argument)``, ``NaN in result``, ``hang``."""
    if failure.startswith(("NaN in result", "hang")):
        return failure.split(" (")[0]
    kind = failure.split(":", 1)[0]
    return f"{kind} (does not name the argument)" if "[does not name" in failure else kind
