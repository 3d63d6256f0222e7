"""docs/check_rendered.py, the checker of the built HTML, on small hand-written pages."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "docs" / "check_rendered.py"

pytestmark = pytest.mark.skipif(
    not SCRIPT.is_file(), reason="docs/ is absent (tests run outside the source tree)"
)


@pytest.fixture(scope="module")
def checker() -> ModuleType:
    spec = importlib.util.spec_from_file_location("check_rendered", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["check_rendered"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def _fields(*names: str) -> str:
    items = "".join(
        f'<dt class="field-odd">{n}<span class="colon">:</span></dt><dd class="field-odd">'
        f"<p>x</p></dd>"
        for n in names
    )
    return f'<dl class="field-list simple">{items}</dl>'


def _object(name: str, *body: str) -> str:
    return (
        f'<dl class="py function"><dt class="sig sig-object py" id="{name}">{name}()</dt>'
        f"<dd><p>Doc.</p>{''.join(body)}</dd></dl>"
    )


LOCAL_MATHJAX = '<script defer src="_static/mathjax/tex-chtml.js"></script>'


def test_one_field_list_is_clean(checker):
    page = _object("pkg.f", _fields("Parameters", "Returns", "Raises"))
    assert checker.check_page(page) == []


def test_second_parameters_list_is_a_fault(checker):
    # napoleon's list, a Shapes rubric, then autodoc's annotation-typed list
    page = _object(
        "pkg.f",
        _fields("Parameters", "Returns"),
        '<p class="rubric">Shapes</p>',
        _fields("Parameters"),
    )
    faults = checker.check_page(page, "f.html")
    assert faults == ["f.html: pkg.f: field 'Parameters' shown 2 times"]


def test_return_type_next_to_returns_is_a_fault(checker):
    faults = checker.check_page(_object("pkg.g", _fields("Parameters", "Returns", "Return type")))
    assert len(faults) == 1
    assert "pkg.g" in faults[0]
    assert "Return type" in faults[0]


def test_return_type_alone_is_fine(checker):
    assert checker.check_page(_object("pkg.g", _fields("Return type"))) == []


def test_fields_of_nested_objects_count_for_themselves(checker):
    method = _object("pkg.C.m", _fields("Parameters")).replace("py function", "py method")
    cls = _object("pkg.C", _fields("Parameters"), method).replace("py function", "py class")
    assert checker.check_page(cls) == []
    twice = _object("pkg.C.m", _fields("Parameters"), _fields("Parameters"))
    cls = _object("pkg.C", _fields("Parameters"), twice.replace("py function", "py method"))
    faults = checker.check_page(cls)
    assert len(faults) == 1
    assert "pkg.C.m" in faults[0]


def test_a_definition_list_inside_a_field_is_not_a_field(checker):
    inner = '<dl class="simple"><dt>Parameters</dt><dd>a term, not a field</dd></dl>'
    body = _fields("Parameters").replace("<p>x</p>", inner)
    assert checker.check_page(_object("pkg.f", body)) == []


def test_mathjax_from_a_cdn_is_a_fault(checker):
    cdn = '<script src="https://cdn.jsdelivr.net/npm/mathjax@4/tex-mml-chtml.js"></script>'
    page = f'<html><head>{cdn}</head><body><div class="math">x</div></body></html>'
    faults = checker.check_page(page, "p.html")
    assert any("another host" in f for f in faults)
    assert any("no local MathJax" in f for f in faults)
    page = f'<html><head>{LOCAL_MATHJAX}</head><body><div class="math">x</div></body></html>'
    assert checker.check_page(page) == []


def test_page_without_math_needs_no_mathjax(checker):
    assert checker.check_page("<html><body><p>no formulas</p></body></html>") == []


def test_placeholder_thumbnail_is_a_fault(checker):
    page = '<img alt="" src="_static/no_image.png" />'
    faults = checker.check_page(page, "auto_examples/index.html")
    assert len(faults) == 1
    assert "placeholder" in faults[0]
    assert checker.check_page('<img src="_images/sphx_glr_plot_a_thumb.png" />') == []


def test_main_reports_and_exits_nonzero(checker, tmp_path, capsys):
    (tmp_path / "index.html").write_text("<html><body>ok</body></html>", encoding="utf-8")
    assert checker.main([str(tmp_path)]) == 0
    sub = tmp_path / "gen_modules"
    sub.mkdir()
    page = _object("pkg.f", _fields("Parameters"), _fields("Parameters"))
    (sub / "pkg.f.html").write_text(page, encoding="utf-8")
    assert checker.main([str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "gen_modules/pkg.f.html: pkg.f: field 'Parameters' shown 2 times" in out
    assert "1 fault(s) on 1 page(s)" in out


def test_main_without_a_build_fails(checker, tmp_path):
    assert checker.main([str(tmp_path)]) == 1
