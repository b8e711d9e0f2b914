"""Scene TOML loading and validation (DESIGN §2): :func:`load_scene` reads a file,
:func:`scene_from_dict` checks parsed TOML against the schema (:mod:`dofsplat.scene.schema`)
and builds the :class:`~dofsplat.scene.Scene`, models read (:func:`dofsplat.io.read_model`) or
built (:mod:`dofsplat.surfels.shapes`) and moved to world space.

Every error is a one-line :class:`DofsplatError` naming the file and the dotted key
(``model[2].shape``), because a typo in a scene must never silently render a different image.
"""

import dataclasses
import difflib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dofsplat.captures import Capture
from dofsplat.captures.files import read_capture
from dofsplat.captures.sh import display_to_dc
from dofsplat.captures.transform import transform_capture
from dofsplat.colour import linear_to_srgb
from dofsplat.errors import DofsplatError, input_error, warn
from dofsplat.io import model_kind, read_model
from dofsplat.scene import Light, Model, RenderSettings, Scene, ShapeSource
from dofsplat.scene.camera import Camera, Lens
from dofsplat.scene.schema import MESH_FILE_KEYS, SCHEMA, SHAPE_KEYS, SIZE_LENGTHS, Key
from dofsplat.scene.transforms import rotation_matrix, transform_surfels
from dofsplat.scene.validators import Invalid, show, show_number
from dofsplat.surfels import Surfels, shapes


def _find_default_scene() -> Path:
    """The repository's ``scenes/default.toml``, else the copy shipped in the wheel."""
    here = Path(__file__).resolve()
    repo = here.parents[2] / "scenes" / "default.toml"
    packaged = here.parents[1] / "scenes" / "default.toml"
    return repo if repo.is_file() or not packaged.is_file() else packaged


DEFAULT_SCENE_PATH: Path = _find_default_scene()


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene TOML file; every error is one line naming the file."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise DofsplatError(f"{path}: scene file not found") from None
    except UnicodeDecodeError as err:
        raise DofsplatError(f"{path}: not UTF-8 text ({err.reason})") from None
    except OSError as err:
        raise DofsplatError(f"{path}: cannot read scene file ({err.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise DofsplatError(f"{path}: TOML syntax error: {err}") from None
    scene = scene_from_dict(data, path.parent, str(path))
    if not scene.models:
        warn(f"{path}: no [[model]]: the image is the background alone")
    return dataclasses.replace(scene, path=path)


def scene_from_dict(data: dict, base_dir: Path, source: str) -> Scene:
    """Build a Scene from parsed TOML ``data``; model files resolve against ``base_dir``;
    ``source`` (usually the file name) starts every error message."""
    ctx = _Context(source, Path(base_dir))
    _check_unknown(ctx, data, SCHEMA, "", "section")
    camera = _camera(ctx, _table(ctx, data, "camera"))
    lens = _lens(ctx, data.get("lens"))
    render = RenderSettings(**_values(ctx, _table(ctx, data, "render"), "render"))
    lights = [_light(ctx, t, f"light[{i}]") for i, t in enumerate(_array(ctx, data, "light"))]
    models = [_model(ctx, t, i) for i, t in enumerate(_array(ctx, data, "model"))]
    return Scene(camera=camera, lens=lens, render=render, lights=lights, models=models)


@dataclass(frozen=True)
class _Context:
    source: str
    base_dir: Path

    def error(self, key: str, message: str) -> DofsplatError:
        return input_error(self.source, f"'{key}' {message}")


def _check_unknown(ctx: _Context, table: dict, known: dict, prefix: str, what: str) -> None:
    """Reject keys the schema does not know, suggesting the closest known one."""
    for key in table:
        if key not in known:
            hint = difflib.get_close_matches(key, list(known), n=1)
            suggestion = f" (did you mean '{hint[0]}'?)" if hint else ""
            raise input_error(ctx.source, f"unknown {what} '{prefix}{key}'{suggestion}")


def _table(ctx: _Context, data: dict, section: str) -> dict:
    table = data.get(section, {})
    if not isinstance(table, dict):
        raise ctx.error(section, f"must be a table ([{section}]) (got {show(table)})")
    return table


def _array(ctx: _Context, data: dict, section: str) -> list[dict]:
    tables = data.get(section, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ctx.error(section, f"must be an array of tables ([[{section}]])")
    return tables


def _values(ctx: _Context, table: dict, section: str, prefix: str | None = None) -> dict:
    """Validate every key of ``table`` against ``SCHEMA[section]``; absent keys get defaults."""
    prefix = section if prefix is None else prefix
    schema = SCHEMA[section]
    _check_unknown(ctx, table, schema, f"{prefix}.", "key")
    out = {}
    for name, key in schema.items():
        if name in table:
            out[name] = _check(ctx, key, table[name], f"{prefix}.{name}")
        else:
            out[name] = key.default
    return out


def _check(ctx: _Context, key: Key, value: Any, dotted: str) -> Any:
    try:
        return key.check(value)
    except Invalid as err:
        raise ctx.error(dotted + err.key_suffix, err.message) from None


def _camera(ctx: _Context, table: dict) -> Camera:
    v = _values(ctx, table, "camera")
    if v["far"] <= v["near"]:
        raise ctx.error("camera.far", f"must be > camera.near ({show_number(v['near'])}) "
                        f"(got {show(v['far'])})")
    view = np.subtract(v["look_at"], v["position"])
    if not np.any(view):
        raise ctx.error("camera.look_at", "must differ from camera.position")
    up = np.asarray(v["up"], np.float64)
    if np.linalg.norm(np.cross(view, up)) <= 1e-9 * np.linalg.norm(view) * np.linalg.norm(up):
        raise ctx.error("camera.up", "must not be parallel to the view direction")
    return Camera(**v)


def _lens(ctx: _Context, table: Any) -> Lens:
    if table is None:
        return Lens()
    table = _table(ctx, {"lens": table}, "lens")
    v = _values(ctx, table, "lens")
    photographic = [k for k in ("f_number", "focal_length") if k in table]
    if photographic and "aperture_radius" in table:
        raise ctx.error(f"lens.{photographic[0]}",
                        "cannot be combined with lens.aperture_radius (give one form)")
    if len(photographic) == 1:
        other = ({"f_number", "focal_length"} - set(photographic)).pop()
        raise ctx.error(f"lens.{photographic[0]}", f"needs lens.{other} as well")
    aperture = v["aperture_radius"]
    if photographic:
        aperture = v["focal_length"] / (2.0 * v["f_number"])
    return Lens(aperture_radius=aperture, focus_distance=v["focus_distance"], kappa=v["kappa"])


def _light(ctx: _Context, table: dict, prefix: str) -> Light:
    v = _values(ctx, table, "light", prefix)
    if ("position" in table) == ("direction" in table):
        raise ctx.error(prefix, "needs exactly one of 'position' (point light) or "
                        "'direction' (directional light)")
    return Light(**v)


def _model(ctx: _Context, table: dict, index: int) -> Model:
    prefix = f"model[{index}]"
    v = _values(ctx, table, "model", prefix)
    if ("file" in table) == ("shape" in table):
        raise ctx.error(prefix, "needs exactly one of 'file' (a model file) or 'shape' "
                        f"({', '.join(show(s) for s in shapes.SHAPES)})")
    if "file" in table:
        for key in SHAPE_KEYS:
            if key in table:
                raise ctx.error(f"{prefix}.{key}", "is only valid with 'shape', not 'file'")
        mesh_options = {key.removeprefix("mesh_"): v[key] for key in MESH_FILE_KEYS
                        if key in table}
        capture = _read_capture_file(ctx, v["file"], prefix)
        if capture is not None:
            for key in MESH_FILE_KEYS:
                if key in table:
                    raise ctx.error(f"{prefix}.{key}", "is only valid with a mesh 'file', not a "
                                    "capture")
            if v["color"] is not None:
                capture = _flat_colour(capture, v["color"])
            capture = transform_capture(capture, rotation_matrix(v["rotate_deg"]), v["scale"],
                                        v["translate"])
            return Model(name=v["name"] or Path(v["file"]).stem, surfels=None,
                         opacity=v["opacity"], two_sided=v["two_sided"],
                         specular=v["specular"], shininess=v["shininess"], capture=capture)
        surfels = _read_model_file(ctx, v["file"], prefix, mesh_options)
        if v["color"] is not None:
            surfels.color[:] = np.asarray(v["color"], np.float32)
        name = v["name"] or Path(v["file"]).stem
        source = None
    else:
        for key in MESH_FILE_KEYS:
            if key in table:
                raise ctx.error(f"{prefix}.{key}", "is only valid with a mesh 'file'")
        surfels, params = _build_shape(ctx, v, table, prefix)
        name = v["name"] or v["shape"]
        source = ShapeSource(v["shape"], params, tuple(v["translate"]), tuple(v["rotate_deg"]),
                             float(v["scale"]))
    surfels = transform_surfels(surfels, v["translate"], v["rotate_deg"], v["scale"])
    return Model(name=name, surfels=surfels, opacity=v["opacity"], two_sided=v["two_sided"],
                 specular=v["specular"], shininess=v["shininess"], source=source)


def _read_capture_file(ctx: _Context, file: str, prefix: str) -> Capture | None:
    """The capture in a model file (a 3DGS or 2DGS PLY, a ``.splat``); None for any other
    kind of file (read as surfels by :func:`_read_model_file`, which reports a missing one)."""
    path = ctx.base_dir / file
    if not path.is_file():
        return None
    try:
        return read_capture(path) if model_kind(path) == "capture" else None
    except DofsplatError as err:
        raise DofsplatError(f"{ctx.source}: {prefix}: {err}") from None


def _flat_colour(capture: Capture, color: tuple[float, float, float]) -> Capture:
    """The capture with one view-independent colour, ``color`` (linear RGB): the degree-0
    coefficients of its display value, the higher degrees zero."""
    sh = np.zeros_like(capture.sh)
    sh[:, 0] = display_to_dc(linear_to_srgb(np.asarray(color, np.float64)))
    return Capture(capture.position, capture.scale, capture.rotation, capture.opacity, sh,
                   capture.kind)


def _read_model_file(ctx: _Context, file: str, prefix: str, mesh_options: dict) -> Surfels:
    """The surfels of a model file, read by its kind (dofsplat.io.read_model: surfel PLY,
    PCD point cloud, or a mesh sampled into surfels as ``mesh_options`` say)."""
    path = ctx.base_dir / file
    if path.is_dir():
        raise input_error(ctx.source, f"'{prefix}.file': is a folder, not a model file: {path}")
    if not path.is_file():
        raise input_error(ctx.source, f"'{prefix}.file': model file not found: {path}")
    try:
        return read_model(path, compute_area=True, **mesh_options)
    except DofsplatError as err:
        raise DofsplatError(f"{ctx.source}: {prefix}: {err}") from None


def _build_shape(ctx: _Context, v: dict, table: dict, prefix: str) -> tuple[Surfels, dict]:
    """The shape's surfels (model space) and the keywords that built them."""
    shape = v["shape"]
    for key, allowed in SHAPE_KEYS.items():
        if key in table and shape not in allowed:
            raise ctx.error(f"{prefix}.{key}", f"is not a parameter of shape {show(shape)}")
    params: dict[str, Any] = {
        "spacing": v["spacing"],
        "pattern": None if v["pattern"] == "none" else v["pattern"],
        "color2": v["color2"],
        "pattern_scale": v["pattern_scale"],
        "seed": v["seed"],
    }
    if v["color"] is not None:
        params["color"] = v["color"]
    if shape == "sphere":
        params["radius"] = v["radius"]
    elif v["size"] is not None:
        if len(v["size"]) != SIZE_LENGTHS[shape]:
            raise ctx.error(f"{prefix}.size", f"must be a list of {SIZE_LENGTHS[shape]} numbers "
                            f"for shape {show(shape)} (got {show(list(v['size']))})")
        params["size"] = v["size"]
    try:
        return shapes.make_shape(shape, **params), params
    except ValueError as err:
        raise ctx.error(prefix, f"cannot build shape {show(shape)}: {err}") from None
