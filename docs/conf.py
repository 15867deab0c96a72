"""Sphinx configuration of the workbook's site: these pages, the notebooks and the API reference.

`make docs` runs `sphinx-build -c docs . out/site` from the repository's root, so that the
pages (docs/*.md) and the notebooks (notebooks/*.ipynb) link to each other by the same
relative paths as on a code host. A notebook is rendered from its executed copy in
out/executed/ (which `make test-full` writes, in full mode) when there is one, and is
executed here otherwise (in full mode: `make docs` unsets WORKBOOK_QUICK).
"""
from __future__ import annotations

import importlib
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXECUTED = ROOT / "out" / "executed"
NOTEBOOKS = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
SUBPACKAGES = ["base", "geometry", "world", "sim", "view", "perception", "learning", "recognition",
               "manipulation", "jobs", "exercises", "grading", "cli"]

project = "Tabletop Perception Workbook"
author = "the workbook's authors"
copyright = "the workbook's authors, MIT licence"
root_doc = "docs/index"

extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.autosummary"]
include_patterns = ["docs/**", "notebooks/*.ipynb"]
exclude_patterns = [".venv", "out", "notebooks/out", "docs/conf.py", ".git", "build"]

# Markdown: GitHub's heading slugs, so that `page.md#a-heading` works both here and on a code host.
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

# Notebooks: rendered from out/executed/ where present; the others are executed here.
_absent = [name for name in NOTEBOOKS if not (EXECUTED / name).is_file()]
# WORKBOOK_DOCS_EXECUTION=off renders the absent ones without outputs (a quick look at the pages).
nb_execution_mode = os.environ.get("WORKBOOK_DOCS_EXECUTION", "force" if _absent else "off")
nb_execution_excludepatterns = [f"notebooks/{name}" for name in NOTEBOOKS if name not in _absent]
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# The API reference: autosummary tables and autodoc entries, no stub pages.
autosummary_generate = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"
add_module_names = False

html_theme = "sphinx_book_theme"
html_title = "Tabletop Perception Workbook"
html_theme_options = {"show_toc_level": 2}
html_static_path: list = []


def use_executed_copy(app, docname, source):
    """Give MyST-NB the executed notebook from out/executed/ instead of the stripped one."""
    name = docname.split("/")[-1] + ".ipynb"
    if docname.startswith("notebooks/") and (EXECUTED / name).is_file():
        source[0] = (EXECUTED / name).read_text(encoding="utf-8")


def plain_docstring(app, what, name, obj, options, lines):
    """Show a docstring as the package writes it: plain text, not reStructuredText.

    The first paragraph (the summary) stays prose, with `names` as code and every other
    reStructuredText mark escaped; the rest, whose indented field lists are not meant as
    reStructuredText, becomes a literal block, so that no docstring can break the build.
    """
    if not lines:
        return
    cut = lines.index("") if "" in lines else len(lines)
    summary = " ".join(line.strip() for line in lines[:cut])
    parts = re.split(r"(`[^`]+`)", summary)
    summary = "".join(f"\\ ``{part[1:-1]}``\\ " if part.startswith("`") and part.endswith("`") and len(part) > 1
                      else re.sub(r"([\\*|`_])", r"\\\1", part) for part in parts)
    rest = lines[cut:]
    while rest and not rest[0].strip():
        rest.pop(0)
    lines[:] = [summary] + (["", "::", ""] + ["   " + line for line in rest] if rest else [])


def subpackage_api(name: str) -> list[str]:
    """reStructuredText for one subpackage: a summary table of its `__all__`, then each documented name."""
    module = importlib.import_module(f"workbook.{name}")
    rows = [f"   {member}" for member in module.__all__ if callable(getattr(module, member))]
    return [f".. currentmodule:: workbook.{name}", "", ".. autosummary::", "   :nosignatures:", "",
            *rows, "", f".. automodule:: workbook.{name}", "   :members:", ""]


def expand_api(app, docname, source):
    """Replace each `<!-- api: NAME -->` line of a page with that subpackage's reference."""
    lines = []
    for line in source[0].splitlines():
        if line.startswith("<!-- api: ") and line.endswith(" -->"):
            name = line[len("<!-- api: "):-len(" -->")]
            lines += ["```{eval-rst}", *subpackage_api(name), "```"]
        else:
            lines.append(line)
    source[0] = "\n".join(lines) + "\n"


def redirect_root(app, exception):
    """The site's own index.html, which sends a browser on to docs/index.html."""
    if exception is None and app.builder.format == "html":
        Path(app.outdir, "index.html").write_text(
            '<!DOCTYPE html><meta charset="utf-8"><title>Tabletop Perception Workbook</title>'
            '<meta http-equiv="refresh" content="0; url=docs/index.html">'
            '<a href="docs/index.html">The Tabletop Perception Workbook</a>\n', encoding="utf-8")


def setup(app):
    app.connect("autodoc-process-docstring", plain_docstring)
    app.connect("source-read", use_executed_copy)
    app.connect("source-read", expand_api)
    app.connect("build-finished", redirect_root)
