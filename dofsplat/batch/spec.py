"""Batch specs: a scene, fixed settings and animated parameters, read from TOML and validated.

A spec (see docs/batch.md) names a scene, a frame count, an output pattern and
optional ``[settings]`` (the render command's overrides, fixed for every frame) and
``[animate.*]`` tracks: ``focus_distance``, ``aperture_radius`` and ``kappa`` keyed by
``[frame, value]`` pairs, and ``camera`` keyed by tables giving any of ``position``, ``look_at``,
``up`` and ``fov_y``. Each track is interpolated over the frames by its ``interpolation``:

- ``step``: hold each key's value until the next key;
- ``linear``: straight lines between keys;
- ``smooth``: ease in and out at every key (cubic Hermite with zero slopes there);
- ``cubic``: a C2 cubic spline through all keys (natural ends; may overshoot between keys);
- ``pchip``: a monotone cubic through all keys (C1, never overshoots).

The curves are scipy's (``scipy.interpolate``). Before the first key and after the last the
first and last values hold. ``focus_distance`` is interpolated in dioptres (1/P): the CoC is
linear in 1/P, so a pull changes the blur evenly, and ``inf`` (1/P = 0) is a valid key.

Every error is one line naming the spec file and the key (and the frame, for a value that
only one frame gets wrong).
"""

import dataclasses
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dofsplat.errors import DofsplatError
from dofsplat.scene import Scene
from dofsplat.scene.loading import scene_from_dict
from dofsplat.scene.overrides import OVERRIDES, apply_overrides, override_key
from dofsplat.scene.schema import SCHEMA
from dofsplat.scene.validators import Invalid, show

INTERPOLATIONS = ("step", "linear", "smooth", "cubic", "pchip")
LENS_TRACKS = ("focus_distance", "aperture_radius", "kappa")
CAMERA_FIELDS = ("position", "look_at", "up", "fov_y")
IMAGE_SUFFIXES = (".png", ".exr")
DEFAULT_OUTPUT = "frames/frame_####.png"
MANIFEST_NAME = "manifest.json"
TOP_KEYS = ("scene", "frames", "output", "manifest", "settings", "animate")
#: Largest frame count accepted (a typo must not queue a billion frames).
MAX_FRAMES = 1_000_000


@dataclass(frozen=True)
class Track:
    """One animated quantity: key frames, values (K, D) and how to interpolate them."""

    name: str
    frames: np.ndarray  # (K,) int, strictly increasing
    values: np.ndarray  # (K, D) float
    interpolation: str = "linear"

    def evaluate(self, frame: int) -> np.ndarray:
        return interpolate(self.frames, self.values, self.interpolation, frame)


@dataclass
class BatchSpec:
    path: Path
    scene_path: Path
    frames: int
    output: str  # file pattern with one run of '#'; relative: to the current directory
    manifest: Path  # relative: to the current directory
    settings: dict[str, Any] = field(default_factory=dict)
    tracks: dict[str, Track] = field(default_factory=dict)  # "focus_distance", "camera.position"

    def frame_path(self, frame: int) -> Path:
        return Path(frame_file(self.output, frame))

    @property
    def digest_base(self) -> str:
        """What every frame's result depends on besides its own parameters: the scene file's
        bytes and the fixed settings (a change re-renders the frames)."""
        h = hashlib.sha256(self.scene_path.read_bytes())
        h.update(json.dumps(self.settings, sort_keys=True).encode())
        return h.hexdigest()


def frame_file(pattern: str, frame: int) -> str:
    """The pattern's run of '#' replaced by the zero-padded frame number."""
    match = re.search(r"#+", pattern)
    return pattern[: match.start()] + f"{frame:0{len(match.group())}d}" + pattern[match.end():]


# --- interpolation -----------------------------------------------------------------------------


def interpolate(frames: np.ndarray, values: np.ndarray, kind: str, frame: float) -> np.ndarray:
    """The value (D,) at ``frame`` of the curve through (frames, values) of the given kind."""
    from scipy.interpolate import CubicHermiteSpline, CubicSpline, PchipInterpolator

    frames = np.asarray(frames, np.float64)
    values = np.asarray(values, np.float64).reshape(len(frames), -1)
    t = float(np.clip(frame, frames[0], frames[-1]))
    if len(frames) == 1:
        return values[0].copy()
    if kind == "step":
        return values[np.searchsorted(frames, t, side="right") - 1].copy()
    if kind == "linear":
        return np.array([np.interp(t, frames, values[:, d]) for d in range(values.shape[1])])
    if kind == "smooth":
        curve = CubicHermiteSpline(frames, values, np.zeros_like(values), axis=0)
    elif kind == "cubic":
        curve = CubicSpline(frames, values, axis=0, bc_type="natural")
    elif kind == "pchip":
        curve = PchipInterpolator(frames, values, axis=0)
    else:  # validated when the spec is read
        raise ValueError(f"unknown interpolation {kind!r}")
    return np.asarray(curve(t), np.float64).reshape(-1)


# --- reading -----------------------------------------------------------------------------------


class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, key: str, message: str) -> DofsplatError:
        where = f"{self.path}: '{key}'" if key else f"{self.path}:"
        return DofsplatError(f"{where} {message}")

    def unknown(self, table: dict, known: tuple[str, ...], prefix: str) -> None:
        import difflib

        for key in table:
            if key not in known:
                hint = difflib.get_close_matches(key, list(known), n=1)
                suggestion = f" (did you mean '{hint[0]}'?)" if hint else ""
                raise self.error("", f"unknown key '{prefix}{key}'{suggestion}")


def load_spec(path: str | Path) -> BatchSpec:
    """Read and validate a batch spec TOML file (every error one line naming the file)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise DofsplatError(f"{path}: batch spec not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DofsplatError(f"{path}: cannot read batch spec ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise DofsplatError(f"{path}: TOML syntax error: {err}") from None
    r = _Reader(path)
    r.unknown(data, TOP_KEYS, "")
    base = path.parent
    scene = data.get("scene")
    if not isinstance(scene, str) or not scene:
        raise r.error("scene", f"must be the path of a scene TOML file (got {show(scene)})")
    scene_path = base / scene
    if not scene_path.is_file():
        raise r.error("scene", f"scene file not found: {scene_path}")
    frames = data.get("frames")
    if isinstance(frames, bool) or not isinstance(frames, int) or not 1 <= frames <= MAX_FRAMES:
        raise r.error("frames", f"must be an integer in 1..{MAX_FRAMES} (got {show(frames)})")
    output = data.get("output", DEFAULT_OUTPUT)
    if not isinstance(output, str):
        raise r.error("output", f"must be a string (got {show(output)})")
    check_output(f"{path}: 'output'", output)
    manifest = data.get("manifest")
    if manifest is not None and not (isinstance(manifest, str) and manifest.endswith(".json")):
        raise r.error("manifest", f"must be a .json file name (got {show(manifest)})")
    settings = _settings(r, data.get("settings", {}))
    tracks = _tracks(r, data.get("animate", {}), frames)
    return BatchSpec(path=path, scene_path=scene_path, frames=frames, output=output,
                     manifest=Path(manifest) if manifest else default_manifest(output),
                     settings=settings, tracks=tracks)


def check_output(where: str, output: str) -> str:
    """A frame file pattern: one run of '#', a .png or .exr extension."""
    if len(re.findall(r"#+", output)) != 1:
        raise DofsplatError(f"{where} must be a file name pattern with one run of '#' for the "
                            f"frame number, e.g. \"{DEFAULT_OUTPUT}\" (got {show(output)})")
    if Path(output).suffix.lower() not in IMAGE_SUFFIXES:
        raise DofsplatError(f"{where} must end in {' or '.join(IMAGE_SUFFIXES)} "
                            f"(got {show(output)})")
    return output


def default_manifest(output: str) -> Path:
    return Path(output).parent / MANIFEST_NAME


def _settings(r: _Reader, table: Any) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise r.error("settings", "must be a table ([settings])")
    r.unknown(table, tuple(OVERRIDES), "settings.")
    out = {}
    for name, value in table.items():
        try:
            out[name] = override_key(name).check(value)
        except Invalid as err:
            raise r.error(f"settings.{name}{err.key_suffix}", err.message) from None
    return out


def _interpolation(r: _Reader, table: dict, prefix: str) -> str:
    kind = table.get("interpolation", "linear")
    if kind not in INTERPOLATIONS:
        raise r.error(f"{prefix}.interpolation", f"must be one of "
                      f"{', '.join(show(k) for k in INTERPOLATIONS)} (got {show(kind)})")
    return kind


def _key_frames(r: _Reader, frames: list, prefix: str) -> np.ndarray:
    for i, f in enumerate(frames):
        if isinstance(f, bool) or not isinstance(f, int) or f < 0:
            raise r.error(f"{prefix}[{i}]", f"frame must be an integer >= 0 (got {show(f)})")
    out = np.asarray(frames, np.int64)
    if len(out) > 1 and np.any(np.diff(out) <= 0):
        i = int(np.flatnonzero(np.diff(out) <= 0)[0]) + 1
        raise r.error(f"{prefix}[{i}]", "key frames must be strictly increasing "
                      f"(frame {out[i]} after {out[i - 1]})")
    return out


def _tracks(r: _Reader, table: Any, n_frames: int) -> dict[str, Track]:
    if not isinstance(table, dict):
        raise r.error("animate", "must be a table of tracks ([animate.focus_distance], ...)")
    r.unknown(table, (*LENS_TRACKS, "camera"), "animate.")
    tracks: dict[str, Track] = {}
    for name, track in table.items():
        prefix = f"animate.{name}"
        if not isinstance(track, dict):
            raise r.error(prefix, "must be a table with 'keys' (and optionally 'interpolation')")
        r.unknown(track, ("keys", "interpolation"), f"{prefix}.")
        kind = _interpolation(r, track, prefix)
        keys = track.get("keys")
        if not isinstance(keys, list) or not keys:
            raise r.error(f"{prefix}.keys", "must be a non-empty list of keys")
        if name == "camera":
            tracks.update(_camera_tracks(r, keys, kind, prefix))
        else:
            tracks[name] = _lens_track(r, name, keys, kind, prefix)
    return tracks


def _lens_track(r: _Reader, name: str, keys: list, kind: str, prefix: str) -> Track:
    check = SCHEMA["lens"][name].check
    frames, values = [], []
    for i, key in enumerate(keys):
        if not isinstance(key, list) or len(key) != 2:
            raise r.error(f"{prefix}.keys[{i}]", f"must be a [frame, value] pair (got {show(key)})")
        frames.append(key[0])
        try:
            value = check(key[1])
        except Invalid as err:
            raise r.error(f"{prefix}.keys[{i}]", err.message) from None
        values.append(value)
    f = _key_frames(r, frames, f"{prefix}.keys")
    v = np.asarray(values, np.float64).reshape(-1, 1)
    if name == "focus_distance":  # in dioptres: the CoC is linear in 1/P; inf is 0
        v = np.where(np.isinf(v), 0.0, 1.0 / np.where(np.isinf(v), 1.0, v))
    return Track(name, f, v, kind)


def _camera_tracks(r: _Reader, keys: list, kind: str, prefix: str) -> dict[str, Track]:
    per_field: dict[str, tuple[list, list]] = {name: ([], []) for name in CAMERA_FIELDS}
    for i, key in enumerate(keys):
        where = f"{prefix}.keys[{i}]"
        if not isinstance(key, dict):
            raise r.error(where, "must be a table {frame = N, position = [...], ...}")
        r.unknown(key, ("frame", *CAMERA_FIELDS), f"{where}.")
        if "frame" not in key:
            raise r.error(where, "needs 'frame'")
        given = [name for name in CAMERA_FIELDS if name in key]
        if not given:
            raise r.error(where, f"gives none of {', '.join(CAMERA_FIELDS)}")
        for name in given:
            try:
                value = SCHEMA["camera"][name].check(key[name])
            except Invalid as err:
                raise r.error(f"{where}.{name}{err.key_suffix}", err.message) from None
            per_field[name][0].append(key["frame"])
            per_field[name][1].append(np.atleast_1d(np.asarray(value, np.float64)))
    tracks = {}
    for name, (frames, values) in per_field.items():
        if frames:
            f = _key_frames(r, frames, f"{prefix}.keys (those giving {name})")
            tracks[f"camera.{name}"] = Track(f"camera.{name}", f, np.stack(values), kind)
    return tracks


# --- per-frame parameters ----------------------------------------------------------------------


def frame_params(spec: BatchSpec, frame: int) -> dict[str, Any]:
    """The animated values at ``frame`` (JSON-ready: floats and lists; inf as the string
    "inf"), only for the quantities the spec animates."""
    params: dict[str, Any] = {}
    for name, track in spec.tracks.items():
        value = track.evaluate(frame)
        if name == "focus_distance":
            inverse = float(value[0])
            params[name] = "inf" if inverse <= 0 else 1.0 / inverse
        elif name == "aperture_radius":
            params[name] = max(float(value[0]), 0.0)  # a spline's overshoot below 0 is 0
        elif name in ("kappa", "camera.fov_y"):
            params[name] = float(value[0])
        else:
            params[name] = [float(x) for x in value]
    return params


def apply_frame(scene: Scene, spec: BatchSpec, params: dict[str, Any], frame: int) -> Scene:
    """``scene`` with the spec's fixed settings and one frame's animated values; a value the
    scene's own checks refuse is an error naming the spec and the frame."""
    where = f"{spec.path}: frame {frame}"
    lens = {k: (math.inf if v == "inf" else v) for k, v in params.items() if k in LENS_TRACKS}
    try:
        scene = apply_overrides(scene, **{**spec.settings, **lens})
    except DofsplatError as err:
        raise DofsplatError(f"{where}: {str(err).removeprefix('override: ')}") from None
    camera = {k.removeprefix("camera."): v for k, v in params.items() if k.startswith("camera.")}
    if camera:
        table = {**dataclasses.asdict(scene.camera), **camera}
        table = {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}
        checked = scene_from_dict({"camera": table}, spec.path.parent, where).camera
        scene = dataclasses.replace(scene, camera=checked)
    return scene


def frame_digest(base: str, params: dict[str, Any]) -> str:
    """Identifies a frame's inputs: a finished frame is skipped only while this matches."""
    h = hashlib.sha256(base.encode())
    h.update(json.dumps(params, sort_keys=True).encode())
    return h.hexdigest()[:32]


def scene_without_models(spec: BatchSpec) -> Scene:
    """The spec's scene with its camera, lens, render settings and lights but no models: cheap
    to load, enough to check every frame's parameters before any rendering starts."""
    from dofsplat.scene.loading import load_scene

    try:
        data = tomllib.loads(spec.scene_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return load_scene(spec.scene_path)  # reports the problem as a scene error
    data.pop("model", None)
    return scene_from_dict(data, spec.scene_path.parent, str(spec.scene_path))
