"""The scene-schema table in the docs is the one the code generates (``schema_markdown``): a
default, bound or key changed in ``dofsplat.scene.schema`` fails here until the docs say so."""

import re
from pathlib import Path

from dofsplat.scene.schema_doc import schema_markdown

REPO = Path(__file__).resolve().parents[1]
#: The marked block: the README today; a page of docs/ once the table moves there.
BLOCK = re.compile(r"<!-- scene-schema:begin\b[^>]*-->\n(.*?)<!-- scene-schema:end -->", re.S)
REGENERATE = ("replace the block with the output of: python -c 'from dofsplat.scene.schema_doc "
              "import schema_markdown; print(schema_markdown(), end=\"\")'")


def _marked_blocks() -> list[tuple[Path, str]]:
    pages = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    return [(page, block) for page in pages if page.is_file()
            for block in BLOCK.findall(page.read_text(encoding="utf-8"))]


def test_the_docs_have_one_scene_schema_table():
    blocks = _marked_blocks()
    assert len(blocks) == 1, ("expected one <!-- scene-schema:begin --> ... "
                              f"<!-- scene-schema:end --> block, found {len(blocks)}: "
                              f"{[str(page.relative_to(REPO)) for page, _ in blocks]}")


def test_the_docs_scene_schema_table_is_the_generated_one():
    (page, block), = _marked_blocks()
    assert block == schema_markdown(), f"{page.relative_to(REPO)}: {REGENERATE}"
