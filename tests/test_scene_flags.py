"""The scene-override flags are made from the override table and the schema: every override has
its flag in each rendering command, parsed as the key's type, with the schema's default in its
help, and applied as the scene file's value would be."""

import argparse
import math

import pytest

from dofsplat.cli import build_parser
from dofsplat.scene.flags import flag_name, load_with_overrides, scene_overrides
from dofsplat.scene.overrides import OVERRIDES, override_key
from dofsplat.scene.schema import default_text

COMMANDS = ("render", "view", "batch")


def _subparser(command: str) -> argparse.ArgumentParser:
    commands = next(a for a in build_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    return commands.choices[command]


def _parse(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(list(argv))


@pytest.mark.parametrize("command", COMMANDS)
def test_every_override_has_its_flag(command):
    flags = {option for action in _subparser(command)._actions
             for option in action.option_strings}
    missing = [flag_name(name) for name in OVERRIDES if flag_name(name) not in flags]
    assert missing == []


def test_help_states_the_schema_defaults():
    helps = {action.dest: action.help for action in _subparser("render")._actions}
    for name in OVERRIDES:
        key = override_key(name)
        default = f"default: the scene's, else {default_text(key, code_mark='')}"
        assert key.doc in helps[name] and default in helps[name]


def test_flags_parse_as_their_keys_types():
    args = _parse("render", "--width", "64", "--focus-distance", "inf", "--kappa", "0.25",
                  "--shading", "phong", "--no-lod", "--layers", "3", "--kernel", "gaussian")
    assert scene_overrides(args) == {"width": 64, "focus_distance": math.inf, "kappa": 0.25,
                                     "layers": 3, "kernel": "gaussian", "shading": "phong",
                                     "lod": False}
    assert scene_overrides(_parse("render")) == {}


def test_abbreviations_and_negative_values_stay_values():
    assert _parse("render", "--focus", "inf").focus_distance == math.inf
    assert _parse("render", "--focus-distance", "-inf").focus_distance == -math.inf
    assert _parse("render", "--aperture-radius", "-1e3").aperture_radius == -1000.0


def test_shading_flag_lights_the_scene(tmp_path):
    (tmp_path / "s.toml").write_text('[[model]]\nshape = "sphere"\n[[light]]\n'
                                     'direction = [0, 0, -1]\n')
    scene = load_with_overrides(_parse("render", str(tmp_path / "s.toml"), "--shading", "phong"))
    assert scene.render.shading == "phong" and len(scene.lights) == 1


@pytest.mark.parametrize(("argv", "needle"), [
    (["--shading", "flat"], "invalid choice: 'flat'"),
    (["--samples", "1.5"], "invalid int value: '1.5'"),
    (["--focus-distance", "nan"], "must be a number or inf"),
])
def test_unparsable_values_are_one_line(capsys, argv, needle):
    with pytest.raises(SystemExit):
        _parse("render", *argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dofsplat: error:") and needle in err[0]
