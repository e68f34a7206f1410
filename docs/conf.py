"""Sphinx configuration of pcc-pin's reference: ``make docs`` (warnings are errors)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the source tree's package, installed or not

project = "pcc-pin"
author = "pcc-pin contributors"
copyright = "pcc-pin contributors, BSD-3-Clause"  # noqa: A001 - Sphinx's name

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",  # the docstrings' Args/Returns/Raises sections (Google style)
    "sphinx.ext.mathjax",   # :math: and myst's $...$ rendered in the browser
    "myst_parser",          # docs/*.md, README sections included from the repository root
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3  # README's in-page links (#conventions, ...)

autodoc_member_order = "bysource"
autodoc_typehints = "description"  # type hints beside each argument, not in the signature
# a package's __all__ re-exports its modules' names: each is documented where it is defined
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
# optional extras and compiled parts: documented without importing what they need
autodoc_mock_imports = ["crocoddyl", "motioncapture", "dask", "distributed"]
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# The docstrings name their symbols in double backticks (``q``, ``phi``): literals, not
# cross-references; nitpicky stays off (a type hint Sphinx cannot resolve is not an error).
nitpicky = False
suppress_warnings = ["myst.header"]  # README sections start below the top heading level

html_theme = "alabaster"
html_title = "pcc-pin"
html_static_path: list[str] = []
