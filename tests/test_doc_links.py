"""Every link in README.md and docs/*.md resolves (issue 14).

Relative links and images must name a file or folder of the repository (inside it); a
``#anchor`` must be a heading of the target Markdown file under GitHub's slug rules (or an
explicit ``id``/``name`` anchor); external ``http(s)`` links are only checked for form: the
suite never touches the network. Links inside fenced code blocks and code spans are not links.
The checker itself is tested on small documents with known good and broken links.
"""

import re
import unicodedata
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from conftest import REPO

DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
_CODE_SPAN = re.compile(r"(`+)(?!`).*?(?<!`)\1(?!`)")
# [text](target "title") and ![alt](target): the text may hold one level of brackets (an image
# inside a link), the parentheses one level of parentheses (a URL with some).
_INLINE = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(((?:[^()]|\([^()]*\))*)\)")
#: An inline link's destination, then an optional title.
_DESTINATION = re.compile(r"""\s*(<[^>]*>|\S+)(?:\s+(?:"[^"]*"|'[^']*'|\([^)]*\)))?\s*""")
_REFERENCE_DEFINITION = re.compile(r"^ {0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)")
_AUTOLINK = re.compile(r"<((?:https?|mailto):[^>\s]*)>")
_HTML_ATTRIBUTE = re.compile(r"""<[a-zA-Z][^>]*?\b(?:href|src)\s*=\s*["']([^"']*)["']""")
_HTML_ANCHOR = re.compile(r"""<[a-zA-Z][^>]*?\b(?:id|name)\s*=\s*["']([^"']*)["']""")
_ATX_HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$")
_SETEXT_UNDERLINE = re.compile(r"^ {0,3}(=+|-+)[ \t]*$")
#: GitHub's line anchors on a non-Markdown file: #L10, #L10-L20.
_LINE_ANCHOR = re.compile(r"^L\d+(-L\d+)?$")


def prose_lines(text: str, blank_code: bool = True) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, with code spans blanked out (links in
    them are no links) unless ``blank_code`` is false (a heading's text keeps them)."""
    lines, fence = [], None
    for number, line in enumerate(text.splitlines(), 1):
        match = _FENCE.match(line)
        if fence is None and match:
            fence = match.group(1)
        elif fence is not None:
            if match and match.group(1)[0] == fence[0] and len(match.group(1)) >= len(fence):
                fence = None
        elif blank_code:
            lines.append((number, _CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line)))
        else:
            lines.append((number, line))
    return lines


def links(text: str) -> list[tuple[int, str]]:
    """(line number, target) of every link and image of a Markdown document."""
    found = []
    for number, line in prose_lines(text):
        targets = [_destination(m.group(1)) for m in _INLINE.finditer(line)]
        targets += [m.group(1) for m in _REFERENCE_DEFINITION.finditer(line)]
        targets += [m.group(1) for m in _AUTOLINK.finditer(line)]
        targets += [m.group(1) for m in _HTML_ATTRIBUTE.finditer(line)]
        found += [(number, t[1:-1] if t.startswith("<") and t.endswith(">") else t)
                  for t in targets]
    return found


def _destination(inside: str) -> str:
    """The target of an inline link from what its parentheses hold; all of it, spaces and
    all, when that is no destination and title (then the target is reported as malformed)."""
    match = _DESTINATION.fullmatch(inside)
    return match.group(1) if match else inside


def heading_text(raw: str) -> str:
    """A heading's rendered text: code spans, links, images, HTML tags and emphasis reduced to
    the text they show."""
    text = re.sub(r"(`+)(.*?)\1", lambda m: m.group(2).strip(), raw)
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = re.sub(r"<[^>]+>", "", text)
    text = re.sub(r"(\*+|(?<!\w)_+|_+(?!\w))", "", text)
    return text


def github_slug(heading: str) -> str:
    """GitHub's anchor for a heading: its text lower-cased, every character that is not a
    letter, digit, space, hyphen or underscore dropped, each space a hyphen."""
    text = heading_text(heading).strip().lower()
    kept = "".join(c for c in text
                   if c in " -_" or unicodedata.category(c)[0] in "LN" or c.isdigit())
    return kept.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every anchor a Markdown document defines: its headings' slugs (a repeated slug gets -1,
    -2, ... as on GitHub) and explicit id/name attributes."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    prose = prose_lines(text, blank_code=False)
    headings = []
    for i, (number, line) in enumerate(prose):
        match = _ATX_HEADING.match(line)
        if match:
            headings.append(match.group(2))
        elif (_SETEXT_UNDERLINE.match(line) and i > 0 and prose[i - 1][0] == number - 1
              and prose[i - 1][1].strip() and not _ATX_HEADING.match(prose[i - 1][1])):
            headings.append(prose[i - 1][1].strip())
        out.update(m.group(1) for m in _HTML_ANCHOR.finditer(line))
    for heading in headings:
        slug = github_slug(heading)
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        out.add(slug if count == 0 else f"{slug}-{count}")
    return out


def link_problem(document: Path, target: str, root: Path = REPO) -> str | None:
    """Why ``target`` (a link in ``document``) does not resolve; None when it does."""
    parts = urlsplit(target)
    if parts.scheme in ("http", "https"):
        host = parts.hostname or ""
        named = re.fullmatch(r"[A-Za-z0-9-]+(\.[A-Za-z0-9-]+)+|localhost", host)
        if not named or re.search(r"\s", target):
            return f"malformed URL {target!r}"
        return None
    if parts.scheme == "mailto":
        return None if re.fullmatch(r"[^@\s]+@[^@\s]+\.\w+", parts.path) else f"bad {target!r}"
    if parts.scheme or target.startswith("//"):
        return f"unexpected scheme in {target!r}"
    if not target:
        return "empty link"
    path = unquote(parts.path)
    if path.startswith("/"):
        return f"absolute path {target!r} (GitHub resolves it against the site, not the repo)"
    file = (document.parent / path).resolve() if path else document
    if not file.is_relative_to(root.resolve()):
        return f"{target!r} leaves the repository"
    if not file.exists():
        return f"{target!r}: no such file {file.relative_to(root.resolve())}"
    if parts.fragment:
        anchor = unquote(parts.fragment)
        if file.suffix.lower() == ".md":
            if anchor not in anchors(file.read_text(encoding="utf-8")):
                return f"{target!r}: no heading with the anchor #{anchor} in {file.name}"
        elif not (file.is_file() and _LINE_ANCHOR.match(anchor)):
            return f"{target!r}: #{anchor} is no anchor of {file.name}"
    return None


def test_the_documents_exist_and_have_links():
    assert DOCUMENTS[0].exists()
    assert len(links(DOCUMENTS[0].read_text(encoding="utf-8"))) >= 5  # the README's figures


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_link_resolves(document):
    text = document.read_text(encoding="utf-8")
    problems = [f"{document.name}:{line}: {problem}" for line, target in links(text)
                if (problem := link_problem(document, target)) is not None]
    assert not problems, "\n".join(problems)


# --- the checker itself -----------------------------------------------------------------------

@pytest.mark.parametrize(("heading", "slug"), [
    ("Quick start (a fresh machine with Python ≥ 3.11 and Mesa EGL)",
     "quick-start-a-fresh-machine-with-python--311-and-mesa-egl"),
    ("Every scene against the lens (`dofsplat bench accuracy`, `docs/bench-accuracy.json`)",
     "every-scene-against-the-lens-dofsplat-bench-accuracy-docsbench-accuracyjson"),
    ("Where we depart from DESIGN.md (and why)", "where-we-depart-from-designmd-and-why"),
    ("**Bold** and _emphasis_ and snake_case", "bold-and-emphasis-and-snake_case"),
    ("A [link](https://example.com) here", "a-link-here"),
    ("Überblick: Größe", "überblick-größe"),
])
def test_github_slug(heading, slug):
    assert github_slug(heading) == slug


def test_checker_finds_broken_links_and_passes_good_ones(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "other.md").write_text(
        "# Other page\n\nSetext title\n---\n\n## Level of detail (`bench lod`, `docs/lod.json`)\n"
        "```\n# not a heading\n```\n")
    (tmp_path / "docs" / "figure.png").write_bytes(b"\x89PNG")
    (tmp_path / "code.py").write_text("x = 1\n")
    readme = tmp_path / "README.md"
    readme.write_text(
        "# Title\n\n## Usage\n\n## Usage\n\n<a id=\"custom\"></a>\n"
        "[ok](docs/other.md) [ok](docs/other.md#other-page) [ok](docs/other.md#setext-title)\n"
        "[ok](docs/other.md#level-of-detail-bench-lod-docslodjson)\n"
        "[bad](docs/other.md#not-a-heading)\n"
        "![ok](docs/figure.png) [ok](#usage) [ok](#usage-1) [ok](#custom) [ok](code.py#L1-L2)\n"
        "[ok](https://example.com/a?b=c#d) <https://example.org> [ok](docs)\n"
        "[ref]: docs/figure.png\n"
        "`[not a link](missing.md)`\n"
        "```\n[not a link](missing.md)\n```\n"
        "[bad](docs/missing.md) ![bad](docs/missing.png) [bad](#nowhere)\n"
        "[bad](docs/other.md#usage) [bad](https://no host) [bad](http:/example.com)\n"
        "[ok](http://localhost:8265) [ok](https://en.wikipedia.org/wiki/Bokeh_(disambiguation))\n"
        "[bad](/README.md) [bad](../outside.md) [bad](ftp://example.com) [bad](code.py#x)\n"
        "[bad ref]: docs/gone.png\n"
        "<img src=\"docs/missing.svg\">\n")
    found = links(readme.read_text())
    assert "missing.md" not in [t for _, t in found]  # code is no link
    problems = {t: link_problem(readme, t, tmp_path) for _, t in found}
    good = [t for t, p in problems.items() if p is None]
    bad = [t for t, p in problems.items() if p is not None]
    assert good == ["docs/other.md", "docs/other.md#other-page", "docs/other.md#setext-title",
                    "docs/other.md#level-of-detail-bench-lod-docslodjson",
                    "docs/figure.png", "#usage", "#usage-1", "#custom", "code.py#L1-L2",
                    "https://example.com/a?b=c#d", "docs", "https://example.org",
                    "http://localhost:8265", "https://en.wikipedia.org/wiki/Bokeh_(disambiguation)"]
    assert bad == ["docs/other.md#not-a-heading", "docs/missing.md", "docs/missing.png",
                   "#nowhere", "docs/other.md#usage",
                   "https://no host", "http:/example.com", "/README.md", "../outside.md",
                   "ftp://example.com", "code.py#x", "docs/gone.png", "docs/missing.svg"]
