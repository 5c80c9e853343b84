"""Sphinx configuration of the followbench documentation site (``nox -s docs``).

Every Markdown page in docs/ is part of the site (MyST); the index's table of contents
picks up new pages by pattern (``planners-*`` for each planner family, then any other
page), so adding a page needs no change here. The API reference (docs/api/) is generated
from the docstrings with autodoc. The build runs with ``-W --keep-going``: a broken link,
a missing page or a docstring that does not parse fails it.

Why Sphinx (with MyST) rather than MkDocs + mkdocstrings: the docstrings follow Sphinx's
conventions (````literals````, ``:class:`` / ``:func:`` roles, ``#:`` comments documenting
dataclass fields), which autodoc reads as they are and mkdocstrings does not; MyST reads the
GitHub-flavoured Markdown pages unchanged, so they read the same on GitHub and in the site.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path
from typing import Any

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
# strict about what breaks (links, anchors, pages, docstrings), not about style: a skipped
# heading level or a sketch in a ```json block does not fail the build
suppress_warnings = ["myst.header", "misc.highlighting_failure"]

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


def _repository_links(app: Any, doctree: Any) -> None:
    """A link from a page to a file of the repository outside docs/ (``../examples/x.py``)
    works on GitHub but has no page in the site: show its text there, unlinked. A link to a
    file that does not exist is left alone, so that it fails the build."""
    from docutils import nodes
    from sphinx import addnodes

    docs = Path(app.srcdir).resolve()
    repo = docs.parent
    for node in list(doctree.findall(addnodes.pending_xref)):
        target = str(node.get("reftarget", ""))
        if node.get("reftype") != "myst" or not target or "://" in target or target.startswith("#"):
            continue
        if node.get("refdomain") == "doc":  # a Markdown file: MyST made it a document name
            found = [p for p in (Path(target + s) for s in (".md", ".rst")) if p.is_absolute() and p.exists()]
            path = found[0].resolve() if found else docs / target
        else:
            here = Path(app.env.doc2path(node.get("refdoc", app.env.docname))).parent
            path = (here / target.split("#", 1)[0]).resolve()
        if path.exists() and repo in path.parents and docs not in (path, *path.parents):
            node.replace_self(nodes.inline("", "", *node.children) if node.children else nodes.literal(target, target))


def setup(app: Any) -> None:
    app.connect("doctree-read", _repository_links)
