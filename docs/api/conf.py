# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Sphinx configuration of the API reference (``bash scripts/docs.sh``; HTML in build/docs)."""
import os
import sys

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "deepc_ros"
author = "deepc_ros developers"
copyright = "2026, deepc_ros developers"  # noqa: A001 (Sphinx's name)
extensions = ["sphinx.ext.autodoc", "numpydoc"]
root_doc = "index"
exclude_patterns = ["_build"]
html_theme = "alabaster"
# The docstrings are numpydoc; their class pages list methods once, from the class's own
# docstrings (no autosummary stubs: the sections render inline).
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the signatures and the Parameters sections say it already
nitpicky = False
