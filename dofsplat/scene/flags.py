"""The overrides on the command line: one flag per entry of
:data:`~dofsplat.scene.overrides.OVERRIDES`, for every command that renders a scene (``render``,
``view``, ``batch``).

Everything about a flag comes from the override table and the scene schema: its name (the key,
``_`` written ``-``), its type (the key's check: integer, number, number or ``inf``, choice,
on/off), its help (the key's meaning, type and default) and, through
:func:`~dofsplat.scene.overrides.apply_overrides`, the check of its value. The command line then
cannot offer a setting the scene file lacks, or state a default the scene does not use.
"""

import argparse
import math
from typing import Any

from dofsplat.errors import warn
from dofsplat.scene import Scene
from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene
from dofsplat.scene.overrides import OVERRIDES, apply_overrides, override_key
from dofsplat.scene.schema import Key, default_text
from dofsplat.scene.validators import Boolean, Choice, Number, Validator


def flag_name(name: str) -> str:
    """The command-line flag of override ``name``: ``lod_bias`` -> ``--lod-bias``."""
    return "--" + name.replace("_", "-")


def add_scene_overrides(parser: argparse.ArgumentParser | argparse._ArgumentGroup,
                        scene_help: str = "scene TOML (default: the default scene)") -> None:
    """The scene argument and the override flags shared by every command that renders."""
    parser.add_argument("scene", nargs="?", help=scene_help)
    for name in OVERRIDES:
        key = override_key(name)
        parser.add_argument(flag_name(name), dest=name, help=_help(key), **_value_kind(key.check))


def scene_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The overrides given on the command line, by name (flags not given are left out)."""
    return {name: getattr(args, name) for name in OVERRIDES if getattr(args, name) is not None}


def load_with_overrides(args: argparse.Namespace) -> Scene:
    """The command line's scene (the default scene without one) with its overrides applied."""
    scene = apply_overrides(load_scene(args.scene or DEFAULT_SCENE_PATH),
                            **scene_overrides(args))
    if args.samples is not None and scene.render.method != "accum":
        warn(f"--samples applies to method accum only; ignored by method {scene.render.method}")
    return scene


def _number_or_inf(text: str) -> float:
    """A number, ``inf`` included, for a key that takes inf; nan is refused while parsing."""
    value = float(text)
    if math.isnan(value):
        raise argparse.ArgumentTypeError("must be a number or inf")
    return value


def _value_kind(check: Validator) -> dict[str, Any]:
    """The ``add_argument`` options that parse what ``check`` accepts (its bounds are checked
    afterwards by ``apply_overrides``, with the scene file's messages)."""
    if isinstance(check, Boolean):
        return {"action": argparse.BooleanOptionalAction, "default": None}
    if isinstance(check, Choice):
        return {"choices": check.options}
    if isinstance(check, Number):
        if check.integer:
            return {"type": int}
        return {"type": _number_or_inf if check.allow_inf else float}
    raise TypeError(f"no command-line form for a {type(check).__name__} override")


def _help(key: Key) -> str:
    """The key's meaning, its type where argparse does not show it, and its default: the scene
    file's value, which is the schema's default where the file does not give one."""
    kind = "" if isinstance(key.check, Choice | Boolean) else f"{key.check.describe()}; "
    text = f"{key.doc} ({kind}default: the scene's, else {default_text(key, code_mark='')})"
    return text.replace("%", "%%")  # argparse formats help with %
