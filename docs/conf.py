"""Sphinx configuration of the l1coord documentation.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html``.
"""

import os
import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "_ext"))
# the same compile caches as the test suite (read by Numba when it is first imported)
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache" / "numba"))
os.environ.setdefault("L1COORD_CACHE_DIR", str(ROOT / ".numba_cache" / "loops"))
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import l1coord  # noqa: E402

project = "l1coord"
author = "l1coord developers"
copyright = "l1coord developers"
release = l1coord.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.doctest",
    "numpydoc",
    "myst_parser",
    "sphinx-mathjax-offline",  # MathJax served with the site: the pages need no network
    "l1coord_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "Thumbs.db", ".DS_Store"]
templates_path = []

# autodoc / numpydoc
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc Parameters sections carry the types
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# MyST: headings get anchors so pages can link to sections
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

# doctest: the docstrings' examples and the tutorials' code blocks
doctest_global_setup = "import numpy as np"

html_theme = "pydata_sphinx_theme"
html_title = f"l1coord {release}"
# the chapter titles are long: the whole table of contents goes in the side bar, not the
# top bar
html_sidebars = {"**": ["globaltoc.html"]}
html_theme_options = {
    "navbar_center": [],
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "footer_start": ["copyright"],
    "footer_end": [],
}
# the theme's colour mode when the reader has chosen none (its script reports an empty one)
html_context = {"default_mode": "auto"}
html_favicon = "_static/favicon.svg"  # else browsers ask for /favicon.ico, which is not there
html_static_path = []
html_show_sourcelink = False
html_copy_source = False

# cross-references: every reference into l1coord must resolve (the build runs with -n);
# the documentation is built offline, so references into other libraries stay plain text
nitpicky = True
nitpick_ignore_regex = [
    (
        r"py:.*",
        r"(numpy|scipy|sympy|xarray|dask|distributed|matplotlib|networkx|numba|"
        r"tqdm|netCDF4|zarr|control)(\..*)?",
    ),
    (r"py:.*", r"(dataclasses|pathlib|os|typing|collections|enum|json|math|abc)(\..*)?"),
]
