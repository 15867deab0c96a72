"""The README and the pages in docs/ hold together: the README stays short, every relative link
in them reaches a file (and the heading it names), and the built site has no broken link.

The site is checked when WORKBOOK_DOCS_SITE names it (`make docs` does, after building
out/site); the checker itself is tried on a made-up site either way.
"""
from __future__ import annotations

import os
import re
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").rglob("*.md"))
MAX_README_LINES = 150

FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.M)


def prose(text: str) -> str:
    """The markdown without its code blocks and inline code, where a link is only an example."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def slug(heading: str) -> str:
    """A heading's anchor as GitHub and MyST (myst_heading_anchors) make it."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    return {slug(h) for h in HEADING.findall(FENCE.sub("", page.read_text(encoding="utf-8")))}


def broken_links(page: Path, root: Path = ROOT) -> list[str]:
    """Every relative link of a markdown page that reaches no file, or no heading of it."""
    broken = []
    for target in LINK.findall(prose(page.read_text(encoding="utf-8"))):
        parts = urlsplit(target)
        if parts.scheme or target.startswith("//"):
            continue
        path = (page.parent / unquote(parts.path)).resolve() if parts.path else page
        if not path.exists():
            broken.append(f"{page.relative_to(root)}: {target} (no such file)")
        elif parts.fragment and path.suffix == ".md" and parts.fragment not in anchors(path):
            broken.append(f"{page.relative_to(root)}: {target} (no such heading)")
    return broken


class _Refs(HTMLParser):
    """The ids of an HTML page and the relative addresses it refers to."""

    def __init__(self):
        super().__init__()
        self.ids, self.refs = set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        for key in ("id", "name"):
            if attrs.get(key) and (key == "id" or tag == "a"):
                self.ids.add(attrs[key])
        for key in ("href", "src"):
            value = attrs.get(key)
            if value and not urlsplit(value).scheme and not value.startswith(("//", "data:")):
                self.refs.append(value)


def site_broken_links(site: Path) -> list[str]:
    """Every relative href or src of a built site that reaches no file, or no id in it."""
    pages = {}
    for html in site.rglob("*.html"):
        if "_static" in html.relative_to(site).parts:   # the theme's templates, not pages
            continue
        refs = _Refs()
        refs.feed(html.read_text(encoding="utf-8", errors="replace"))
        pages[html.resolve()] = refs
    broken = []
    for html, refs in sorted(pages.items()):
        for ref in refs.refs:
            parts = urlsplit(ref)
            target = (html.parent / unquote(parts.path)).resolve() if parts.path else html
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{html.relative_to(site.resolve())}: {ref} (no such file)")
            elif parts.fragment and target in pages and unquote(parts.fragment) not in pages[target].ids:
                broken.append(f"{html.relative_to(site.resolve())}: {ref} (no such anchor)")
    return broken


def test_the_readme_is_short():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines; move detail into docs/"


def test_the_readme_gives_exactly_two_commands_under_two_commands():
    text = README.read_text(encoding="utf-8")
    section = text.split("## Two commands", 1)[1].split("\n## ", 1)[0]
    block = FENCE.search(section).group(0)
    commands = [line for line in block.splitlines()[1:-1] if line.strip()]
    assert [c.split("#")[0].split() for c in commands] == [["make", "demo"], ["make", "test"]]


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    assert broken_links(page) == []


def test_the_layout_page_draws_the_layers_in_the_order_the_layer_test_holds():
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        from test_layers import LAYER_PLAN
    finally:
        sys.path.pop(0)
    text = (ROOT / "docs" / "layout.md").read_text(encoding="utf-8")
    block = FENCE.search(text.split("## The subpackages", 1)[1]).group(0)
    assert [line.split()[0] for line in block.splitlines()[1:-1]] == LAYER_PLAN


def code_spans(page: Path) -> list[str]:
    return INLINE_CODE.findall(FENCE.sub("", page.read_text(encoding="utf-8")))


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_name_and_file_the_pages_cite_exists(page):
    """`workbook.x.Name` must import and `tests/...`, `bench/...`, `data/...` (and the like) exist,
    so that a page cannot go on naming what the code no longer has."""
    import importlib
    import warnings
    warnings.simplefilter("ignore", FutureWarning)   # a page may cite an old path, which warns when imported
    missing = []
    for span in (s.strip("`") for s in code_spans(page)):
        name = re.match(r"workbook(\.\w+)+", span)
        if name and not span.startswith("workbook/"):
            parts, obj = name.group(0).split("."), None
            for cut in range(len(parts), 0, -1):   # the longest importable module, then attributes
                try:
                    obj = importlib.import_module(".".join(parts[:cut]))
                except ImportError:
                    continue
                try:
                    for attr in parts[cut:]:
                        obj = getattr(obj, attr)
                except AttributeError:
                    obj = None
                break
            if obj is None:
                missing.append(name.group(0))
        path = re.match(r"(tests|bench|data|models|docs|workbook|notebooks|\.ci)/[\w./-]*", span)
        if path and not any(c in span for c in "*<>N") and not (ROOT / path.group(0)).exists():
            missing.append(path.group(0))
    assert missing == [], f"{page.relative_to(ROOT)} cites what does not exist: {missing}"


def test_the_command_line_page_gives_only_flags_the_commands_take():
    import argparse
    from workbook.cli import build_parser
    commands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    text = (ROOT / "docs" / "command-line.md").read_text(encoding="utf-8")
    wrong, seen = [], set()
    for block in (m.group(0) for m in FENCE.finditer(text)):
        command = None
        for line in block.splitlines():
            words = line.split()
            if words[:3] == ["python", "-m", "workbook"] and len(words) > 3:
                command = words[3]
            if command is None:
                continue
            seen.add(command)
            flags = set(commands[command]._option_string_actions)
            wrong += [f"{command} {flag}" for flag in re.findall(r"(?<![\w-])--[a-z][a-z-]*", line)
                      if flag not in flags]
    assert seen == set(commands), f"commands without a line: {sorted(set(commands) - seen)}"
    assert wrong == []


def test_the_link_checkers_find_a_missing_file_and_a_missing_anchor(tmp_path):
    (tmp_path / "a.md").write_text("# Top\n\n## A part\n\n[ok](b.md#b-part) [self](#a-part) [gone](c.md) "
                                   "[no heading](b.md#nowhere) `[code](x.md)` [web](https://example.org)\n")
    (tmp_path / "b.md").write_text("# B part\n")
    assert broken_links(tmp_path / "a.md", tmp_path) == ["a.md: c.md (no such file)",
                                                         "a.md: b.md#nowhere (no such heading)"]
    site = tmp_path / "site"
    (site / "docs").mkdir(parents=True)
    (site / "docs" / "index.html").write_text('<a href="page.html#here">x</a><a href="page.html#gone">y</a>'
                                              '<img src="../_static/missing.png"><a href="https://x.org/">z</a>')
    (site / "docs" / "page.html").write_text('<section id="here"></section><a href="index.html">back</a>')
    assert site_broken_links(site) == ["docs/index.html: page.html#gone (no such anchor)",
                                       "docs/index.html: ../_static/missing.png (no such file)"]


@pytest.mark.skipif(not os.environ.get("WORKBOOK_DOCS_SITE"), reason="set WORKBOOK_DOCS_SITE (make docs does)")
def test_every_relative_link_of_the_built_site_resolves():
    site = Path(os.environ["WORKBOOK_DOCS_SITE"])
    site = site if site.is_absolute() else ROOT / site
    assert (site / "docs" / "index.html").is_file(), f"no site built in {site}"
    assert site_broken_links(site) == []
