"""Sphinx configuration of softprio's user guide and API reference (built by the test suite,
``tests/test_docs.py``, with warnings as errors)."""

project = "softprio"
author = "softprio developers"
copyright = "2026, softprio developers"

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}
# Docstrings use "Attributes:"/"Args:" sections (napoleon) and ``literal`` markup.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True

html_theme = "furo"
html_title = "softprio"
