"""Every Python code block of ``docs/*.rst`` and ``README.md`` runs, in page order.

The blocks of one page run one after the other in one namespace, in a fresh temporary folder
(so they may write files), after the page's *setup*: hidden code that makes the files and
objects a block refers to (``cloud.npy``, a folder of photos, VGGT's stand-in). In reST the
setup is a comment, ``.. code setup:`` followed by an indented block (a comment is never
rendered); in Markdown an HTML comment ``<!-- code setup: ... -->``. A page's blocks are the
``.. code-block:: python`` directives (reST) and the fenced ```` ```python ```` blocks
(Markdown). A page without Python blocks is not collected.

A block that needs VGGT's weights runs with :class:`symplane.torch.TinyVGGT`, the documented
small stand-in with VGGT's output layout (``aggregator``, ``point_head``), set up as ``vggt``.
"""

from __future__ import annotations

import doctest
import os
import re
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
PAGES = [*sorted(DOCS.glob("*.rst")), ROOT / "README.md"]

_RST_BLOCK = re.compile(
    r"^( *)\.\. (code-block:: python|code setup:)[^\n]*\n((?:\1 +.*\n|[ \t]*\n)+)", re.M
)
_MD_BLOCK = re.compile(r"^```python\n(.*?)^```", re.M | re.S)
_MD_SETUP = re.compile(r"^<!-- code setup:\n(.*?)^-->", re.M | re.S)


def code_blocks(page: Path) -> list[tuple[str, int, str]]:
    """``(kind, line, code)`` of the page's setup and Python blocks, in order."""
    text = page.read_text(encoding="utf-8")
    found = []
    if page.suffix == ".rst":
        for m in _RST_BLOCK.finditer(text):
            body = m.group(3)
            # the directive's options (":caption: x") are not code
            lines = [ln for ln in textwrap.dedent(body).splitlines() if not ln.startswith(":")]
            kind = "setup" if m.group(2).startswith("code setup") else "block"
            found.append((m.start(), kind, "\n".join(lines)))
    else:
        for m in _MD_BLOCK.finditer(text):
            found.append((m.start(), "block", m.group(1)))
        for m in _MD_SETUP.finditer(text):
            found.append((m.start(), "setup", m.group(1)))
    found.sort()
    return [(kind, text.count("\n", 0, pos) + 1, code) for pos, kind, code in found]


PYTHON_PAGES = [p for p in PAGES if p.is_file() and any(k == "block" for k, _, _ in code_blocks(p))]


@pytest.mark.skipif(not DOCS.is_dir(), reason="docs/ is absent (tests run outside the tree)")
def test_some_pages_have_code() -> None:
    assert len(PYTHON_PAGES) >= 8


@pytest.mark.parametrize("page", PYTHON_PAGES, ids=lambda p: p.name)
def test_code_blocks_run(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("SYMPLANE_REPO", str(ROOT))
    namespace: dict[str, object] = {"__name__": f"docs_{page.stem}"}
    for kind, line, code in code_blocks(page):
        if code.lstrip().startswith(">>>"):  # an interactive session: its outputs are checked
            _run_session(code, namespace, f"{page.name}:{line}")
            continue
        try:
            exec(compile(code, f"{page.name}:{line}", "exec"), namespace)
        except Exception as err:  # name the block in the failure
            raise AssertionError(f"{page.name}, {kind} at line {line} fails: {err!r}") from err
    os.chdir(ROOT)


def _run_session(code: str, namespace: dict[str, object], where: str) -> None:
    """Run a ``>>>`` block as a doctest in ``namespace``: each output must match."""
    test = doctest.DocTestParser().get_doctest(code, namespace, where, where, 0)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    runner = doctest.DocTestRunner(optionflags=flags)
    report: list[str] = []
    runner.run(test, out=report.append, clear_globs=False)
    assert runner.failures == 0, f"{where}:\n" + "".join(report)
