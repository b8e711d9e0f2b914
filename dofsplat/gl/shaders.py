"""Load GLSL programs from the ``shaders/`` files by name.

Each stage source is assembled as ``#version``, the shared constants as ``#define``s, the
program's feature switches, then the file with its ``#include "x.glsl"`` lines expanded. Every
file gets its own GLSL source-string number through ``#line``, so a compile error is reported
against the file name and line it came from.
"""

import re
from functools import cache
from pathlib import Path

import moderngl
import numpy as np

from dofsplat.constants import GLSL_DEFINES
from dofsplat.errors import DofsplatError

GLSL_VERSION = "#version 430 core"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)
# Mesa: "0:12(5): error: ...", NVIDIA: "0(12) : error ...".
_LOG_LOCATION = re.compile(r"\b(\d+)(?::(\d+)\(\d+\)|\((\d+)\))")


def shader_dir() -> Path:
    """The shader folder: inside the installed package, or at the repository root."""
    here = Path(__file__).resolve().parents[1]
    for candidate in (here / "shaders", here.parent / "shaders"):
        if candidate.is_dir():
            return candidate
    raise DofsplatError(f"shader folder not found next to {here}")


@cache
def _read(name: str) -> str:
    path = shader_dir() / name
    try:
        return path.read_text()
    except OSError as err:
        raise DofsplatError(f"cannot read shader {path}: {err.strerror}") from err


def _format_define(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def assemble(name: str, defines: dict[str, object]) -> tuple[str, list[str]]:
    """Source of shader ``name`` with includes expanded; returns it and the file of each
    source-string number used in ``#line`` directives."""
    files: list[str] = []
    lines = [GLSL_VERSION]
    lines += [f"#define {k} {_format_define(v)}" for k, v in GLSL_DEFINES.items()]
    lines += [f"#define {k} {_format_define(v)}" for k, v in defines.items()]

    def expand(file_name: str, stack: tuple[str, ...]) -> str:
        if file_name in stack:
            raise DofsplatError(f"shader include cycle: {' -> '.join((*stack, file_name))}")
        number = len(files)
        files.append(file_name)
        out = []
        for line_no, line in enumerate(_read(file_name).splitlines(), start=1):
            match = _INCLUDE.match(line)
            if match:
                out.append(expand(match.group(1), (*stack, file_name)))
                out.append(f"#line {line_no + 1} {number}")
            else:
                out.append(line)
        return f"#line 1 {number}\n" + "\n".join(out)

    lines.append(expand(name, ()))
    return "\n".join(lines) + "\n", files


def _with_file_names(log: str, files: list[str]) -> str:
    def name(match: re.Match) -> str:
        number = int(match.group(1))
        line = match.group(2) or match.group(3)
        return f"{files[number]}:{line}" if number < len(files) else match.group(0)

    first = next((ln for ln in log.splitlines() if "error" in ln.lower()), log.strip())
    return _LOG_LOCATION.sub(name, first, count=1).strip()


def load_program(
    ctx: moderngl.Context,
    *,
    vertex: str,
    geometry: str | None = None,
    fragment: str | None = None,
    defines: dict[str, object] | None = None,
    varyings: tuple[str, ...] = (),
) -> moderngl.Program:
    """Compile and link a program from shader files; errors name the file and line."""
    defines = defines or {}
    stages = {"vertex_shader": vertex, "geometry_shader": geometry, "fragment_shader": fragment}
    sources: dict[str, str] = {}
    all_files: dict[str, list[str]] = {}
    for stage, file_name in stages.items():
        if file_name is not None:
            sources[stage], all_files[stage] = assemble(file_name, defines)
    try:
        return ctx.program(**sources, varyings=list(varyings))
    except moderngl.Error as err:
        log = str(err)
        stage = next((s for s in stages if s.split("_")[0] in log.lower()), "vertex_shader")
        files = all_files.get(stage, [stages[stage] or "?"])
        raise DofsplatError(f"GLSL error in {_with_file_names(log, files)}") from err


def set_uniforms(program: moderngl.Program, values: dict[str, object]) -> None:
    """Set the uniforms the program uses; ones the compiler removed as unused are skipped."""
    for key, value in values.items():
        if key in program:
            member = program[key]
            if isinstance(value, (list, tuple)) or hasattr(value, "shape"):
                member.write(_as_bytes(value))
            else:
                member.value = value


def _as_bytes(value) -> bytes:
    array = np.asarray(value)
    dtype = np.int32 if array.dtype.kind in "iu" else np.float32
    return np.ascontiguousarray(array, dtype=dtype).tobytes()
