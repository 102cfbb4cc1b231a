"""Sphinx configuration of the nimc_toolbox documentation.

Build (offline, warnings are errors, as CI does)::

    python -m sphinx -W -b html docs docs/_build/html

Nothing is fetched at build time: there is no intersphinx, and the gallery links the
examples' code only to this site's own API pages. Nor when the pages are read: MathJax
is served from the site's own ``_static`` (sphinx-mathjax-offline). The gallery runs every script of
``examples/``; the slow ones read ``NIMC_EXAMPLES_QUICK`` (set to 1 here unless it is
set already) and run a smaller case. ``NIMC_EXAMPLES_QUICK=0`` builds the full runs
(about 15 minutes on two cores).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))  # document (and run the examples on) this checkout
sys.path.insert(0, str(HERE / "_ext"))

os.environ.setdefault("NIMC_EXAMPLES_QUICK", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import nimc_toolbox  # noqa: E402

project = "nimc_toolbox"
author = "nimc_toolbox contributors"
copyright = "nimc_toolbox contributors"  # noqa: A001
release = nimc_toolbox.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 copied into _static: pages need no network either
    "sphinx.ext.viewcode",
    "matplotlib.sphinxext.plot_directive",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "nimc_docs",  # docs/_ext/nimc_docs.py: module constants' docstrings, `nimc` help
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "notes",  # notes for the maintainers, not pages of the site
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.json",
    "auto_examples/*.md5",
]
templates_path = ["_templates"]

# -- autodoc, autosummary, numpydoc ------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's Parameters sections say the types
autodoc_inherit_docstrings = True
numpydoc_show_class_members = False  # autodoc's :members: lists them once
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True

# -- MyST --------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# -- sphinx-gallery ----------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"\.py$",  # run every example, not only plot_*.py
    "within_subsection_order": "nimc_docs.ExampleOrder",
    "abort_on_example_error": True,
    "download_all_examples": False,
    "remove_config_comments": True,
    "image_scrapers": ("matplotlib",),
    "doc_module": ("nimc_toolbox",),
    "backreferences_dir": "api/generated/backreferences",
    "show_memory": False,
    "min_reported_time": 0,
    "capture_repr": (),
}

# -- matplotlib's plot directive (figures of the theory pages, drawn at build time) ------
plot_formats = [("png", 110)]
plot_html_show_formats = False
plot_html_show_source_link = False
plot_include_source = True

# -- HTML --------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"nimc_toolbox {release}"
html_static_path: list[str] = []
html_show_sourcelink = True
