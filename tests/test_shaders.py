"""Shader loading: includes, shared #defines, GLSL errors reported by file and line, and the
setup outputs declared alike in GLSL and Python."""

import re

import pytest

from dofsplat import constants
from dofsplat.constants import GLSL_DEFINES
from dofsplat.errors import DofsplatError
from dofsplat.gl import shaders
from dofsplat.gl.passes import SETUP_STRUCT_VARIABLES
from dofsplat.screen_splats import SETUP_OUTPUTS, SETUP_STRUCTS


def test_includes_expand_and_constants_are_defined():
    source, files = shaders.assemble("visibility.frag", {"PEEL": 1})
    assert files == ["visibility.frag", "common.glsl", "screen_splat.glsl", "splat_fragment.glsl"]
    assert source.startswith(shaders.GLSL_VERSION)
    for name in GLSL_DEFINES:
        assert f"#define {name} " in source
    assert "#define PEEL 1" in source
    assert "#include" not in source


def test_glsl_error_names_file_and_line(renderer, monkeypatch):
    real_read = shaders._read

    def fake_read(name):
        if name == "broken.frag":
            return '#include "common.glsl"\nout vec4 color;\nvoid main() {\n  color = oops;\n}\n'
        return real_read(name)

    monkeypatch.setattr(shaders, "_read", fake_read)
    with renderer.ctx, pytest.raises(DofsplatError) as err:  # another test may own the current one
        shaders.load_program(renderer.ctx, vertex="fullscreen.vert", fragment="broken.frag")
    message = str(err.value)
    assert "broken.frag:4" in message and "oops" in message
    assert "\n" not in message


def test_include_cycle_is_an_error(monkeypatch):
    monkeypatch.setattr(shaders, "_read", lambda name: f'#include "{name}"\n')
    with pytest.raises(DofsplatError, match="cycle"):
        shaders.assemble("a.glsl", {})


def _glsl_type(width: int) -> str:
    return "float" if width == 1 else f"vec{width}"


def test_setup_output_structs_match_screen_splats():
    """screen_splat.glsl's structs hold ScreenSplats's fields, in its order, with its widths,
    each in the struct its annotation names (its transform-feedback layout and read-back)."""
    source = shaders.shader_dir().joinpath("screen_splat.glsl").read_text()
    source = re.sub(r"//[^\n]*", "", source)
    structs = re.findall(r"struct\s+(\w+)\s*\{([^}]*)\};", source)
    assert [name for name, _ in structs] == list(SETUP_STRUCTS)
    glsl = [(struct, member_type, member)
            for struct, body in structs
            for member_type, member in re.findall(r"(\w+)\s+(\w+)\s*;", body)]
    python = [(o.struct, _glsl_type(o.width), o.name) for o in SETUP_OUTPUTS]
    assert glsl == python
    assert set(SETUP_STRUCT_VARIABLES) == set(SETUP_STRUCTS)



def test_texture_units_are_distinct():
    # Every program that draws quads declares the peel mask's sampler beside its own: two
    # samplers of one program on one unit would read the same texture.
    units = {name: value for name, value in vars(constants).items() if name.endswith("_UNIT")}
    assert len(set(units.values())) == len(units), units
