"""Check the built HTML documentation for faults that Sphinx does not warn about.

``python docs/check_rendered.py docs/_build/html`` exits 1 and names every fault:

- **Duplicated fields.** An object description (a function, class, method, ...) whose own
  field lists show one of ``Parameters``, ``Returns``, ``Return type``, ``Yields``,
  ``Raises`` or ``Other Parameters`` more than once, or a ``Return type`` next to a
  ``Returns`` (which already gives the type). This is what autodoc's type hints in the
  description did together with the numpydoc sections: a second, annotation-typed parameter
  list (``ArrayT``, ``Any``) and return type under the docstring's own.
- **Math from a CDN.** A ``<script>`` whose ``src`` names MathJax on another host; formulas
  must render offline. A page with math (``class="math"``) must load a local MathJax.
- **Placeholder thumbnails.** A gallery thumbnail that is sphinx-gallery's ``no_image``
  placeholder, i.e. an example that did not run or drew no figure.

It reads only the files (standard library, no network) and is run by ``.ci/run`` and the
docs workflow after ``sphinx-build``; ``tests/docs/test_build.py`` tests it on snippets.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path

#: Field names that an object description must show at most once.
SINGLE_FIELDS = frozenset(
    {"Parameters", "Other Parameters", "Returns", "Return type", "Yields", "Raises"}
)
# HTML elements without an end tag: they never go on the element stack.
_VOID = frozenset(
    {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "wbr"}
)


@dataclass
class _Object:
    """One ``<dl class="py ...">`` object description being read."""

    name: str
    fields: Counter[str] = field(default_factory=Counter)


@dataclass
class _Element:
    tag: str
    obj: _Object | None = None  # set on the <dl> that opens an object description
    field_name: bool = False  # a <dt> of a field list: its text is a field name


class _PageParser(HTMLParser):
    """Collects, per object description, its field names; and the page's scripts and images."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[_Element] = []
        self.objects: list[_Object] = []
        self.scripts: list[str] = []
        self.images: list[str] = []
        self.has_math = False
        self._text: list[str] | None = None

    def _current_object(self) -> _Object | None:
        for el in reversed(self.stack):
            if el.obj is not None:
                return el.obj
        return None

    def _in_field_list(self) -> bool:
        # The nearest enclosing <dl> must be a field list (not a nested object's <dl>).
        for el in reversed(self.stack):
            if el.tag == "dl":
                return el.field_name
        return False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        classes = a.get("class", "").split()
        if "math" in classes:
            self.has_math = True
        if tag == "script" and a.get("src"):
            self.scripts.append(a["src"])
        if tag == "img" and a.get("src"):
            self.images.append(a["src"])
        if tag == "dt" and a.get("id"):
            obj = self._current_object()
            if obj is not None and obj.name == "?":
                obj.name = a["id"]  # the object's first signature line names it
        if tag in _VOID:
            return
        el = _Element(tag)
        if tag == "dl" and "py" in classes:
            el.obj = _Object(name="?")
            self.objects.append(el.obj)
        elif tag == "dl" and "field-list" in classes:
            el.field_name = True  # marks "the <dt>s directly in here are field names"
        elif tag == "dt" and self._in_field_list():
            el.field_name = True
            self._text = []
        self.stack.append(el)

    def handle_endtag(self, tag: str) -> None:
        if tag in _VOID:
            return
        # Pop to the matching element; tolerate unclosed inner elements.
        for i in range(len(self.stack) - 1, -1, -1):
            if self.stack[i].tag == tag:
                break
        else:
            return
        closing = self.stack[i:]
        del self.stack[i:]
        for el in closing:
            if el.tag == "dt" and el.field_name and self._text is not None:
                name = "".join(self._text).strip().rstrip(":").strip()
                obj = self._current_object()
                if obj is not None and name:
                    obj.fields[name] += 1
                self._text = None

    def handle_data(self, data: str) -> None:
        if self._text is not None:
            self._text.append(data)


def check_page(html: str, where: str = "<page>") -> list[str]:
    """The faults of one HTML page, one message each (empty when it is clean).

    Parameters
    ----------
    html : str
        The page's HTML.
    where : str
        The name to put in front of each message.

    Returns
    -------
    list of str
        One message per fault.
    """
    parser = _PageParser()
    parser.feed(html)
    parser.close()
    faults = []
    for obj in parser.objects:
        for name, count in sorted(obj.fields.items()):
            if name in SINGLE_FIELDS and count > 1:
                faults.append(f"{where}: {obj.name}: field {name!r} shown {count} times")
        if obj.fields["Returns"] and obj.fields["Return type"]:
            # Numpydoc's Returns already gives the type; a Return type field repeats it.
            faults.append(f"{where}: {obj.name}: 'Return type' repeats the type under 'Returns'")
    mathjax = [s for s in parser.scripts if "mathjax" in s.lower()]
    for src in mathjax:
        if "://" in src or src.startswith("//"):
            faults.append(f"{where}: MathJax loaded from another host: {src}")
    if parser.has_math and not any("://" not in s and not s.startswith("//") for s in mathjax):
        faults.append(f"{where}: the page has math but loads no local MathJax")
    for src in parser.images:
        if "no_image" in Path(src).name:
            faults.append(f"{where}: placeholder thumbnail {src} (an example drew no figure)")
    return faults


def check_tree(root: Path) -> tuple[int, list[str]]:
    """Check every ``*.html`` file under ``root``; return the page count and the faults."""
    pages = sorted(p for p in root.rglob("*.html") if "_static" not in p.parts)
    faults: list[str] = []
    for page in pages:
        faults += check_page(page.read_text(encoding="utf-8"), str(page.relative_to(root)))
    return len(pages), faults


def _count_pages(faults: Iterable[str]) -> int:
    return len({f.split(":", 1)[0] for f in faults})


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: 0 when the built docs are clean, 1 otherwise."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("html_dir", type=Path, help="sphinx-build's HTML output folder")
    args = ap.parse_args(argv)
    if not (args.html_dir / "index.html").is_file():
        print(f"check_rendered: no index.html in {args.html_dir}", file=sys.stderr)
        return 1
    n_pages, faults = check_tree(args.html_dir)
    for f in faults:
        print(f)
    print(
        f"check_rendered: {n_pages} pages, {len(faults)} fault(s) on {_count_pages(faults)} page(s)"
    )
    return 1 if faults else 0


if __name__ == "__main__":
    sys.exit(main())
