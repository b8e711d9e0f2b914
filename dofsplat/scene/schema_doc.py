"""The scene schema as documentation: the Markdown table of every section and key that
docs/inputs.md shows between its ``scene-schema`` markers (``tests/test_docs_schema.py`` holds
the two equal)."""

from dofsplat.scene.schema import ARRAY_SECTIONS, SCHEMA, SECTION_DOCS, SHAPE_KEYS, default_text


def schema_markdown() -> str:
    """The scene schema as a Markdown table, generated from ``SCHEMA``."""
    lines = ["| Key | Type | Default | Meaning |", "|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        header = f"[[{section}]]" if section in ARRAY_SECTIONS else f"[{section}]"
        lines.append(f"| **`{header}`** | | | {SECTION_DOCS[section]} |")
        for name, key in keys.items():
            meaning = key.doc.replace("|", "\\|")
            if section == "model" and name in SHAPE_KEYS:
                meaning += " *(shape only)*"
            lines.append(f"| `{section}.{name}` | {key.check.describe()} | "
                         f"{default_text(key)} | {meaning} |")
    return "\n".join(lines) + "\n"
