"""Sphinx configuration for the symplane documentation."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import symplane

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "symplane"
author = "the symplane developers"
copyright = "2026, the symplane developers"
release = symplane.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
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
autodoc_typehints = "description"
autodoc_member_order = "bysource"
# The array type variable and torch annotations are not resolvable in the docs build.
nitpicky = False
suppress_warnings = ["autosummary.import_cycle"]

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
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
exclude_patterns = ["_build", "sg_execution_times.rst"]
