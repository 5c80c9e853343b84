"""Sphinx configuration of the followbench documentation site (``nox -s docs``).

Every Markdown page in docs/ is part of the site (MyST); the index's table of contents
picks up new pages by pattern (``planners-*`` for each planner family, then any other
page), so adding a page needs no change here. The API reference (docs/api/) is generated
from the docstrings with autodoc. The build runs with ``-W --keep-going``: a broken link,
a missing page or a docstring that does not parse fails it.
"""

from __future__ import annotations

import importlib.metadata

project = "followbench"
author = "the followbench authors"
copyright = "the followbench authors"  # noqa: A001 - Sphinx's name
try:
    release = importlib.metadata.version("followbench-core")
except importlib.metadata.PackageNotFoundError:  # building from a checkout without an install
    release = "dev"
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.intersphinx",
    "sphinx.ext.viewcode",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "**/.ipynb_checkpoints"]

# MyST: GitHub-flavoured Markdown as the pages are written (they read the same on GitHub)
myst_enable_extensions = ["colon_fence", "deflist", "fieldlist", "strikethrough"]
myst_heading_anchors = 3  # [text](page.md#a-heading) links work as on GitHub
myst_links_external_new_tab = False

# autodoc: the public contracts, documented where they are defined
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_default_options = {"members": True}
autodoc_preserve_defaults = True

intersphinx_mapping: dict[str, tuple[str, str | None]] = {}  # offline builds: no inventories fetched
nitpicky = False  # docstrings name internal helpers that have no page; links to documented objects resolve

html_theme = "furo"
html_title = f"followbench {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
