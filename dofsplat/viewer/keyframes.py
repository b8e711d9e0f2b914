"""Shots recorded in the viewer, as a ``dofsplat batch`` spec (docs/batch.md) and back.

A keyframe is the view as the viewer renders it (camera, lens, render settings). The spec
written for keyframes 0..K-1 puts keyframe k at frame k * ``frames_between`` and animates the
camera and lens between them (a focus pull: ``smooth``, eased in and out at each key, in
dioptres as the batch spec interpolates the focus), with the render settings fixed as
keyframe 0 has them; beside it goes the scene TOML it names (keyframe 0's view, with the models
of the scene the viewer opened). At its key frames the batch renders exactly the keyframes'
views. Loading a spec back gives the scene and the views at its key frames.
"""

import os
import tomllib
from pathlib import Path
from typing import Any

from dofsplat.atomic import atomic_output
from dofsplat.batch.spec import (
    CAMERA_FIELDS,
    LENS_TRACKS,
    apply_frame,
    frame_params,
    load_spec,
)
from dofsplat.errors import DofsplatError
from dofsplat.scene import Scene
from dofsplat.scene.loading import load_scene
from dofsplat.scene.overrides import OVERRIDES
from dofsplat.viewer.toml_writer import dumps, write_scene_toml

#: Frames from one keyframe to the next in a written spec.
FRAMES_BETWEEN = 24
#: How the written spec moves between keyframes.
INTERPOLATION = "smooth"
#: The render settings a spec fixes: every override of the [render] section.
RENDER_SETTINGS = tuple(name for name, section in OVERRIDES.items() if section == "render")


def settings_of(scene: Scene) -> dict[str, Any]:
    """The spec's [settings] for ``scene``: its image size and render settings."""
    settings: dict[str, Any] = {"width": scene.camera.width, "height": scene.camera.height}
    for name in RENDER_SETTINGS:
        value = getattr(scene.render, name)
        if value is not None:  # layers None: automatic, the default
            settings[name] = value
    return settings


def spec_document(keyframes: list[Scene], scene_file: str, output: str,
                  frames_between: int = FRAMES_BETWEEN) -> dict[str, Any]:
    """The batch spec (as a TOML document) that renders ``keyframes`` at frames
    0, ``frames_between``, ... and the moves between them."""
    if not keyframes:
        raise DofsplatError("no keyframes to write (K adds the current view as one)")
    frames = [k * frames_between for k in range(len(keyframes))]
    animate: dict[str, Any] = {}
    for name in LENS_TRACKS:
        animate[name] = {"interpolation": INTERPOLATION,
                         "keys": [[f, float(getattr(s.lens, name))]
                                  for f, s in zip(frames, keyframes, strict=True)]}
    camera_keys = []
    for f, s in zip(frames, keyframes, strict=True):
        key: dict[str, Any] = {"frame": f}
        for name in CAMERA_FIELDS:
            value = getattr(s.camera, name)
            key[name] = [float(v) for v in value] if isinstance(value, tuple) else float(value)
        camera_keys.append(key)
    animate["camera"] = {"interpolation": INTERPOLATION, "keys": camera_keys}
    return {"scene": scene_file, "frames": frames[-1] + 1, "output": output,
            "settings": settings_of(keyframes[0]), "animate": animate}


def write_spec(path: str | os.PathLike, keyframes: list[Scene], source: Path,
               frames_between: int = FRAMES_BETWEEN) -> tuple[Path, Path]:
    """Write the spec of ``keyframes`` at ``path`` (a .toml) and its scene beside it
    (``NAME-scene.toml``: keyframe 0's view with ``source``'s models); the frames go to
    ``NAME-frames/frame_####.exr`` (linear, exact) relative to the folder the batch runs in.
    Returns (spec, scene)."""
    path = Path(path)
    if path.suffix.lower() != ".toml":
        raise DofsplatError(f"{path}: a batch spec must end in .toml")
    scene_path = path.with_name(f"{path.stem}-scene.toml")
    write_scene_toml(scene_path, keyframes[0], source)
    document = spec_document(keyframes, scene_path.name, f"{path.stem}-frames/frame_####.exr",
                             frames_between)
    text = dumps(document, header=f"dofsplat batch spec: {len(keyframes)} keyframe(s) "
                                  "recorded in `dofsplat view`")
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path, scene_path


def differing_settings(keyframes: list[Scene]) -> list[str]:
    """The render settings in which a later keyframe differs from keyframe 0 (a spec fixes
    them as keyframe 0 has them)."""
    first = settings_of(keyframes[0])
    return sorted({name for s in keyframes[1:] for name, value in settings_of(s).items()
                   if first.get(name) != value})


def load_keyframes(path: str | os.PathLike) -> tuple[Path, list[Scene]]:
    """A batch spec's scene file and its views at the spec's key frames (every frame some track
    keys, in order; frame 0 alone where nothing is animated)."""
    spec = load_spec(path)
    scene = load_scene(spec.scene_path)
    frames = sorted({int(f) for track in spec.tracks.values() for f in track.frames}) or [0]
    views = [apply_frame(scene, spec, frame_params(spec, f), f) for f in frames]
    return spec.scene_path, views


def is_batch_spec(path: str | os.PathLike) -> bool:
    """Whether a TOML file is a batch spec (it has ``frames`` and no [camera]) rather than a
    scene; False for a file that cannot be read as TOML (the scene loader reports it)."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return "frames" in data and "camera" not in data

