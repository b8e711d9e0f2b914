"""Shader loading: includes, shared #defines, and GLSL errors reported by file and line."""

import pytest

from dofsplat.constants import GLSL_DEFINES
from dofsplat.errors import DofsplatError
from dofsplat.gl import shaders


def test_includes_expand_and_constants_are_defined():
    source, files = shaders.assemble("visibility.frag", {"PEEL": 1})
    assert files == ["visibility.frag", "common.glsl", "splat_fragment.glsl"]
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
