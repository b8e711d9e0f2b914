"""Writing scenes back as TOML: the viewer's current camera, lens and render settings, with the
lights and models of the scene it was opened from.

``dumps`` is a small TOML writer for what the scene schema and batch specs hold (tables, nested
tables and arrays of tables of booleans, integers, floats, strings, lists and inline tables);
floats are written with ``repr`` so they load back bit for bit, and an infinite focus distance as
TOML's ``inf``.
"""

import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from dofsplat.atomic import atomic_output
from dofsplat.errors import DofsplatError
from dofsplat.jsonfile import json_ready
from dofsplat.scene import Scene
from dofsplat.scene.schema import ARRAY_SECTIONS, SCHEMA

_BARE_KEY = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def _key(name: str) -> str:
    return name if name and set(name) <= _BARE_KEY else _string(name)


def _string(text: str) -> str:
    out = []
    for ch in text:
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            raise ValueError("TOML scene values cannot be nan")
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):  # an inline table: a table inside an array value
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as a TOML scene value")


def _table(path: list[str], table: dict, array_item: bool = False) -> list[str]:
    """The key/value lines of ``table`` under its header (``[a.b]``, or ``[[a.b]]`` for an
    item of an array of tables; none at the top), then its sub-tables and arrays of tables."""
    dotted = ".".join(_key(p) for p in path)
    values = [f"{_key(name)} = {_value(value)}" for name, value in table.items()
              if not isinstance(value, dict) and not _is_table_array(value)]
    # A table of sub-tables only needs no header of its own (TOML defines it implicitly).
    needs_header = path and (array_item or values or len(values) == len(table))
    lines = [f"[[{dotted}]]" if array_item else f"[{dotted}]"] if needs_header else []
    lines += values
    for name, value in table.items():
        if isinstance(value, dict):
            lines += ["", *_table([*path, name], value)]
        elif _is_table_array(value):
            for item in value:
                lines += ["", *_table([*path, name], item, array_item=True)]
    return lines


def dumps(document: dict, header: str = "") -> str:
    """``document`` (tables as dicts, arrays of tables as lists of dicts, at any depth) as TOML
    text; ``header`` lines become leading comments."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    lines += _table([], document)
    text = "\n".join(lines).lstrip("\n")
    return re.sub(r"\n{3,}", "\n\n", text) + "\n"  # one blank line where a header was left out


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(t, dict) for t in value)


# --- scenes -----------------------------------------------------------------------------------


def _section(obj: Any, section: str) -> dict:
    """The schema keys of ``section`` that ``obj`` (a scene dataclass) holds, None left out."""
    out = {}
    for name in SCHEMA[section]:
        if hasattr(obj, name):
            value = getattr(obj, name)
            if value is not None:
                out[name] = json_ready(value, "keep")
    return out


def _rebased_models(models: list[dict], source_dir: Path, out_dir: Path) -> list[dict]:
    """The source's [[model]] tables, their ``file`` paths made relative to the new file."""
    rebased = []
    for table in models:
        table = dict(table)
        if isinstance(table.get("file"), str):
            target = (source_dir / table["file"]).resolve()
            try:
                table["file"] = Path(os.path.relpath(target, out_dir.resolve())).as_posix()
            except ValueError:  # another drive (Windows): keep it absolute
                table["file"] = target.as_posix()
        rebased.append(table)
    return rebased


def scene_document(scene: Scene, source: Path, out_path: Path) -> dict:
    """The TOML document of ``scene`` to be written at ``out_path``: camera, lens and render
    settings from ``scene`` (the viewer's current state), lights from ``scene`` and the
    [[model]] tables of the ``source`` TOML (or ``source`` itself, a model file opened on its
    own), whose model files stay where they are."""
    if Path(source).suffix.lower() != ".toml":  # a model file opened on its own
        data = {"model": [{"file": Path(source).name}]}
    else:
        try:
            data = tomllib.loads(Path(source).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
            raise DofsplatError(f"{source}: cannot read the scene to copy its models: "
                                f"{err}") from None
    lens = scene.lens
    document: dict[str, Any] = {
        "camera": _section(scene.camera, "camera"),
        # aperture_radius only: the f_number / focal_length form would not load back exactly.
        "lens": {"aperture_radius": float(lens.aperture_radius),
                 "focus_distance": float(lens.focus_distance), "kappa": float(lens.kappa)},
        "render": _section(scene.render, "render"),
    }
    lights = [_section(light, "light") for light in scene.lights]
    models = _rebased_models(data.get("model", []), Path(source).parent, Path(out_path).parent)
    for name, tables in zip(ARRAY_SECTIONS, (lights, models), strict=True):
        if tables:
            document[name] = tables
    return document


def write_scene_toml(path: str | os.PathLike, scene: Scene, source: Path) -> Path:
    """Write ``scene`` (see ``scene_document``) to ``path`` atomically."""
    path = Path(path)
    if path.suffix.lower() != ".toml":
        raise DofsplatError(f"{path}: a scene file must end in .toml")
    text = dumps(scene_document(scene, source, path),
                 header=f"dofsplat scene written by `dofsplat view` from {Path(source).name}")
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path
