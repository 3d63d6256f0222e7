"""Sphinx configuration for the symplane documentation."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The package documented is the one in this tree, whatever else is installed.
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")
# The end-to-end examples read it and run their small gallery setting (examples/README.rst).
os.environ["SYMPLANE_GALLERY"] = "1"

import symplane  # noqa: E402

sys.path.insert(0, str(ROOT / "docs"))
from _api import write_api_pages  # noqa: E402

# The API reference: a page per public module, from each module's __all__ (docs/_api.py).
write_api_pages(ROOT / "docs")

project = "symplane"
author = "the symplane developers"
copyright = "2026, the symplane developers"
# One source of the version: the package's __version__ (hatch reads the same line).
release = symplane.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    # MathJax bundled with the docs (copied into _static/mathjax): formulas render offline.
    "sphinx-mathjax-offline",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

# numpydoc-style docstrings, parsed by napoleon; "Shapes" is rendered like a Notes section.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
# Attributes as :ivar: fields: NamedTuple fields are also autodoc members, and two attribute
# directives for one field would be duplicate object descriptions.
napoleon_use_ivar = True
napoleon_custom_sections = [("Shapes", "notes_style")]

autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
# The numpydoc sections already give every parameter's and return value's type: type hints
# added to the description would be a second, annotation-typed Parameters list and a second
# return type (docs/check_rendered.py fails on those), and in the signature they would show
# the internal ArrayT type variable.
autodoc_typehints = "none"
autodoc_member_order = "bysource"
# The array type variable and torch annotations are not resolvable in the docs build.
nitpicky = False
suppress_warnings = ["autosummary.import_cycle"]

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    # Every example in the gallery runs; the two end-to-end ones in their small setting.
    "filename_pattern": r"/(plot_|detect_and_complete|train_detector|photos_to_detector)",
    # quickstart.py is a command-line script shown in the README, not a gallery page.
    "ignore_pattern": r"(quickstart|__init__|_common)\.py",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib",),
    "abort_on_example_error": True,
}

html_theme = "pydata_sphinx_theme"
html_title = f"symplane {release}"
html_static_path = ["_static"]
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}
templates_path: list[str] = []
exclude_patterns = ["_build", "sg_execution_times.rst", "api_modules.inc"]
