"""Sphinx configuration of the activepolicy documentation site.

Build it with ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` from the
repository root (``pip install -e '.[docs]'`` first). Three kinds of page are generated at build
time so they cannot drift from the code: the API reference (from ``activepolicy.__all__`` and
``sims.__all__``), the config reference (from the schema tables of
``activepolicy.runs.config``) and the command line (from ``activepolicy.cli.build_parser``);
the gallery (``docs/examples/``) is run by sphinx-gallery and its figures are the ones drawn in
that build.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import activepolicy  # noqa: E402

project = "activepolicy"
author = "the activepolicy authors"
copyright = "the activepolicy authors, MIT licence"  # noqa: A001
release = activepolicy.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.doctest",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "sphinxarg.ext",
    "apdocs",
]

exclude_patterns = ["_build", "README.md", "examples/README.txt", "**.ipynb_checkpoints"]
templates_path = ["_templates"]
root_doc = "index"

# Every cross-reference inside the project must resolve (-W turns the warning into an error).
# References to other projects' objects (numpy.ndarray in a type hint, say) cannot be checked
# without their inventories, which the build does not download: they are ignored by pattern.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|sklearn|matplotlib|shapely|joblib|numba|filterpy)(\..*)?"),
    (r"py:.*", r"(collections|typing|pathlib|os|dataclasses|argparse|abc|concurrent)(\..*)?"),
    (r"py:.*", r"(Any|Callable|Mapping|Sequence|Iterable|Iterator|Path|ndarray|Figure|Axes)"),
    (r"py:class", r"(int|float|str|bool|dict|list|tuple|None|object|type|array-like)"),
]

# autodoc and autosummary: one page per public name, its signature with the type hints.
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": False}
autodoc_typehints = "signature"
autodoc_member_order = "bysource"

# numpydoc: the docstrings are numpydoc; member tables come from the class template instead.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# sphinx-gallery: every docs/examples/plot_*.py is run at build time; a failing example fails
# the build (only_warn_on_example_error is False), and its figures are drawn in this build.
sphinx_gallery_conf = {
    "examples_dirs": ["examples"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "download_all_examples": False,
    "only_warn_on_example_error": False,
    "abort_on_example_error": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "capture_repr": ("_repr_html_",),
    "matplotlib_animations": False,
    "show_memory": False,
    "default_thumb_file": None,
}

html_theme = "pydata_sphinx_theme"
html_title = f"activepolicy {release}"
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_static_path: list[str] = []
html_show_sourcelink = False

# The examples write their runs into a temporary folder, never into the source tree.
os.environ.setdefault("MPLBACKEND", "Agg")
