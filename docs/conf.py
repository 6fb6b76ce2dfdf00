"""Sphinx configuration of the krang-dyn documentation site (``make docs``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "krang-dyn"
author = "the krang-dyn authors"
copyright = "the krang-dyn authors"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 copied into the site: pages render offline, from disk
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
    "gallery_scenes",  # the viewer example's 3-D scene, embedded in its page
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_ext", "**.ipynb_checkpoints", "sg_execution_times.rst"]

# MyST: $...$ and $$...$$ math, amsmath environments, headings as link targets.
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# The API reference is read from the docstrings (Google style).
autodoc_default_options = {"members": True, "show-inheritance": True, "member-order": "bysource"}
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_attr_annotations = True
napoleon_use_ivar = True  # "Attributes:" as fields: NamedTuple fields are documented once, by autodoc

# Equations carry the report's own numbers (\tag{n}), so MathJax must not number them again.
mathjax3_config = {"tex": {"tags": "none"}}

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",  # run every example
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    # Figures, and the HTML pages an example writes (docs/_ext/gallery_scenes.py).
    "image_scrapers": ("matplotlib", "gallery_scenes.scrape"),
}

html_theme = "furo"
html_title = "krang-dyn"
html_static_path: list[str] = []
