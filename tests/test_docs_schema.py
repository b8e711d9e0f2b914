"""The docs follow the code: the scene-schema table is the one the code generates
(``schema_markdown``), so a default, bound or key changed in ``dofsplat.scene.schema`` fails here
until the docs say so; and the command line's synopsis names every override flag."""

import re
from pathlib import Path

from dofsplat.scene.flags import flag_name
from dofsplat.scene.overrides import OVERRIDES
from dofsplat.scene.schema_doc import schema_markdown

REPO = Path(__file__).resolve().parents[1]
#: The marked block: the README today; a page of docs/ once the table moves there.
BLOCK = re.compile(r"<!-- scene-schema:begin\b[^>]*-->\n(.*?)<!-- scene-schema:end -->", re.S)
REGENERATE = ("replace the block with the output of: python -c 'from dofsplat.scene.schema_doc "
              "import schema_markdown; print(schema_markdown(), end=\"\")'")


def _pages() -> list[Path]:
    return [page for page in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
            if page.is_file()]


def _marked_blocks() -> list[tuple[Path, str]]:
    return [(page, block) for page in _pages()
            for block in BLOCK.findall(page.read_text(encoding="utf-8"))]


def test_the_docs_have_one_scene_schema_table():
    blocks = _marked_blocks()
    assert len(blocks) == 1, ("expected one <!-- scene-schema:begin --> ... "
                              f"<!-- scene-schema:end --> block, found {len(blocks)}: "
                              f"{[str(page.relative_to(REPO)) for page, _ in blocks]}")


def test_the_docs_scene_schema_table_is_the_generated_one():
    (page, block), = _marked_blocks()
    assert block == schema_markdown(), f"{page.relative_to(REPO)}: {REGENERATE}"


def test_the_render_synopsis_names_every_override_flag():
    synopses = [block for page in _pages()
                for block in re.findall(r"```\n(dofsplat render .*?)```",
                                        page.read_text(encoding="utf-8"), re.S)]
    assert len(synopses) == 1
    missing = [flag_name(name) for name in OVERRIDES if f"[{flag_name(name)}" not in synopses[0]]
    assert missing == []
