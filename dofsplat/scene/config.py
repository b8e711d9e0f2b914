"""Scene TOML loading and validation (DESIGN §2).

The schema below (``SCHEMA``) is written once, as data: every section, key, type, bound, default
and one-line meaning. Loading, CLI overrides (:func:`apply_overrides`) and the README table
(:func:`schema_markdown`) all read it, so a default or a bound cannot drift between them. The
defaults themselves are taken from the dataclasses (``Camera``, ``Lens``, ``RenderSettings``,
``Light``, ``Model``) and from :mod:`dofsplat.scene.shapes`, never retyped here.

Every error is a one-line :class:`DofsplatError` naming the file and the dotted key
(``model[2].shape``), because a typo in a scene must never silently render a different image.
"""

import dataclasses
import difflib
import math
import numbers
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dofsplat.constants import KERNELS, MAX_LAYERS
from dofsplat.errors import DofsplatError, input_error, warn
from dofsplat.io import MAX_MESH_SAMPLES, MESH_SAMPLINGS, read_model
from dofsplat.scene import (
    ACCUMULATION_PRECISIONS,
    METHODS,
    SHADINGS,
    Light,
    Model,
    RenderSettings,
    Scene,
)
from dofsplat.scene import shapes as shapes_mod
from dofsplat.scene.camera import Camera, Lens
from dofsplat.surfels import Surfels

#: Largest image side accepted (keeps a typo from asking for a gigantic framebuffer).
MAX_IMAGE_SIZE = 16384


def _find_default_scene() -> Path:
    """The repository's ``scenes/default.toml``, else the copy shipped in the wheel."""
    here = Path(__file__).resolve()
    repo = here.parents[2] / "scenes" / "default.toml"
    packaged = here.parents[1] / "scenes" / "default.toml"
    return repo if repo.is_file() or not packaged.is_file() else packaged


DEFAULT_SCENE_PATH: Path = _find_default_scene()


# --- validators ----------------------------------------------------------------------------------


class Invalid(Exception):
    """A value failed its check; ``key_suffix`` (e.g. "[1]") refines the key it belongs to."""

    def __init__(self, message: str, key_suffix: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.key_suffix = key_suffix


def show(value: Any) -> str:
    """A value written as in TOML, for "(got ...)" in messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "a table"
    return repr(value)


def _fmt(x: float) -> str:
    return f"{x:g}"


def _show_value(value: Any) -> str:
    """A default as it would be written in the TOML file (``inf``, ``[0, 1, 0]``, ``"unlit"``)."""
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_show_value(x) for x in value) + "]"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else _fmt(value)
    return show(value)


@dataclass(frozen=True)
class Number:
    """A float (TOML integers accepted) or, with ``integer``, an int; bools are rejected
    (``true`` where a number belongs is a mistake, not 1)."""

    integer: bool = False
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    allow_inf: bool = False

    def __call__(self, value: Any) -> float | int:
        if self.allow_inf and isinstance(value, str) and value.strip().lower() == "inf":
            return math.inf  # "inf" as a string is what many would write; TOML's is bare inf
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            kind = "an integer" if self.integer else "a number"
            raise Invalid(f"must be {kind}{' or inf' if self.allow_inf else ''} "
                          f"(got {show(value)})")
        if self.integer and not isinstance(value, numbers.Integral):
            raise Invalid(f"must be an integer (got {show(value)})")
        if math.isnan(value):
            raise Invalid("must be a number (got nan)")
        if math.isinf(value) and not self.allow_inf:
            raise Invalid(f"must be finite (got {show(value)})")
        for bound, ok, op in (
            (self.gt, lambda b: value > b, ">"),
            (self.ge, lambda b: value >= b, ">="),
            (self.lt, lambda b: value < b, "<"),
            (self.le, lambda b: value <= b, "<="),
        ):
            if bound is not None and not ok(bound):
                raise Invalid(f"must be {op} {_fmt(bound)} (got {show(value)})")
        if value == -math.inf:  # allow_inf is for +inf only
            raise Invalid("must be finite or inf (got -inf)")
        return int(value) if self.integer else float(value)

    def describe(self) -> str:
        parts = ["int" if self.integer else "float"]
        for bound, op in ((self.gt, ">"), (self.ge, ">="), (self.lt, "<"), (self.le, "<=")):
            if bound is not None:
                parts.append(f"{op} {_fmt(bound)}")
        text = parts[0] + (" " + ", ".join(parts[1:]) if parts[1:] else "")
        return text + (" or inf" if self.allow_inf else "")


@dataclass(frozen=True)
class Vector:
    """A list of ``lengths`` numbers, each checked by ``element``; ``nonzero`` rejects all zeros."""

    lengths: tuple[int, ...] = (3,)
    element: Number = Number()
    nonzero: bool = False

    def __call__(self, value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) not in self.lengths:
            raise Invalid(f"must be a list of {self._count()} numbers (got {show(value)})")
        out = []
        for i, x in enumerate(value):
            try:
                out.append(self.element(x))
            except Invalid as err:
                raise Invalid(err.message, f"[{i}]") from None
        if self.nonzero and not any(out):
            raise Invalid(f"must not be all zeros (got {show(value)})")
        return tuple(out)

    def _count(self) -> str:
        return " or ".join(str(n) for n in self.lengths)

    def describe(self) -> str:
        bounds = self.element.describe().removeprefix("float").strip()
        text = f"{self._count()} floats" + (f" {bounds}" if bounds else "")
        return text + (", not all 0" if self.nonzero else "")


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings."""

    options: tuple[str, ...]

    def __call__(self, value: Any) -> str:
        if not isinstance(value, str) or value not in self.options:
            raise Invalid(f"must be one of {', '.join(show(o) for o in self.options)} "
                          f"(got {show(value)})")
        return value

    def describe(self) -> str:
        return " \\| ".join(show(o) for o in self.options)


@dataclass(frozen=True)
class Boolean:
    """``true`` or ``false`` only: TOML has real booleans, so 0/1 here is a mistake."""

    def __call__(self, value: Any) -> bool:
        if not isinstance(value, bool):
            raise Invalid(f"must be true or false (got {show(value)})")
        return value

    def describe(self) -> str:
        return "bool"


@dataclass(frozen=True)
class String:
    """A non-empty string (an empty file name or label is never what was meant)."""

    def __call__(self, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise Invalid(f"must be a non-empty string (got {show(value)})")
        return value

    def describe(self) -> str:
        return "string"


Validator = Number | Vector | Choice | Boolean | String

# --- the schema -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Key:
    """One scene key: its default (``None``: absent unless given), check and meaning.
    ``default_doc`` replaces the default in the docs where the value alone would mislead."""

    default: Any
    check: Validator
    doc: str
    default_doc: str | None = None


def _default(cls: type, name: str) -> Any:
    """The dataclass field default: the one place a scene default is defined."""
    (f,) = [f for f in dataclasses.fields(cls) if f.name == name]
    return f.default


_CAMERA, _LENS, _RENDER = Camera(), Lens(), RenderSettings()
_NONNEG, _POS = Number(ge=0), Number(gt=0)
_UNIT = Number(ge=0, le=1)
_SIDE = Number(integer=True, gt=0, le=MAX_IMAGE_SIZE)

SCHEMA: dict[str, dict[str, Key]] = {
    "camera": {
        "position": Key(_CAMERA.position, Vector(), "eye position (world)"),
        "look_at": Key(_CAMERA.look_at, Vector(), "point the camera looks at"),
        "up": Key(_CAMERA.up, Vector(nonzero=True), "up direction (not along the view)"),
        "fov_y": Key(_CAMERA.fov_y, Number(gt=0, lt=180), "vertical field of view, degrees"),
        "width": Key(_CAMERA.width, _SIDE, "image width, pixels"),
        "height": Key(_CAMERA.height, _SIDE, "image height, pixels"),
        "near": Key(_CAMERA.near, _POS, "near clipping depth"),
        "far": Key(_CAMERA.far, _POS, "far clipping depth, > near"),
    },
    "lens": {
        "aperture_radius": Key(
            _LENS.aperture_radius, _NONNEG, "thin-lens aperture radius a, scene units (0: pinhole)"
        ),
        "f_number": Key(None, _POS, "with focal_length, instead of aperture_radius: "
                        "a = focal_length / (2 f_number)", "none"),
        "focal_length": Key(None, _POS, "focal length, scene units (with f_number)", "none"),
        "focus_distance": Key(
            _LENS.focus_distance, Number(gt=0, allow_inf=True), "view depth P of the sharp plane"
        ),
        "kappa": Key(_LENS.kappa, _POS,
                     "CoC Gaussian sigma per CoC radius (render.kernel gaussian)"),
    },
    "render": {
        "shading": Key(_RENDER.shading, Choice(SHADINGS),
                       "unlit: surfel colour as is; phong: lit by the [[light]]s"),
        "background": Key(_RENDER.background, Vector(element=_NONNEG), "linear RGB"),
        "method": Key(_RENDER.method, Choice(METHODS),
                      "splat: fast DOF; accum: lens-sampling reference; postfilter: baseline"),
        "samples": Key(_RENDER.samples, Number(integer=True, ge=1),
                       "lens samples of method accum"),
        "layers": Key(_RENDER.layers, Number(integer=True, ge=1, le=MAX_LAYERS),
                      "surface layers per pixel", "auto: as many as the scene needs"),
        "prefilter_variance": Key(_RENDER.prefilter_variance, _NONNEG,
                                  "screen-space anti-aliasing filter variance, px^2"),
        "ambient": Key(_RENDER.ambient, _NONNEG, "phong ambient term, times the surfel colour"),
        "kernel": Key(_RENDER.kernel, Choice(KERNELS),
                      "CoC blur of method splat: disc: the lens's uniform disc; gaussian: a "
                      "Gaussian of its variance (sigma = kappa R)"),
        "lod": Key(_RENDER.lod, Boolean(), "level of detail driven by the blur"),
        "lod_bias": Key(_RENDER.lod_bias, _NONNEG,
                        "LOD blur allowed, as a fraction of the blur variance (0: level 0 only)"),
        "lod_footprint_px": Key(_RENDER.lod_footprint_px, _NONNEG,
                                "LOD also allowed where a node's footprint (sigma) is at most "
                                "this many px, blurred or not (0: the blur alone decides)"),
        "depth_range_scale": Key(_RENDER.depth_range_scale, _POS,
                                 "multiplies each splat's same-surface depth range (epsilon): "
                                 "small splits a surface into layers, large merges surfaces"),
        "accumulation_precision": Key(_RENDER.accumulation_precision,
                                      Choice(ACCUMULATION_PRECISIONS),
                                      "storage of the layers' colour and coverage sums; "
                                      "depth sums stay float32"),
    },
    "light": {
        "position": Key(_default(Light, "position"), Vector(),
                        "point light position (give position or direction)", "none"),
        "direction": Key(_default(Light, "direction"), Vector(nonzero=True),
                         "directional light: the direction the light travels", "none"),
        "color": Key(_default(Light, "color"), Vector(element=_NONNEG), "linear RGB"),
        "intensity": Key(_default(Light, "intensity"), _NONNEG, "scales color"),
    },
    "model": {
        "name": Key(None, String(), "label in logs and errors", "file stem or shape name"),
        "file": Key(None, String(), "model file (surfel PLY, mesh, PCD point cloud; see "
                    "dofsplat.io), relative to the scene file (or give shape)", "none"),
        "shape": Key(None, Choice(tuple(shapes_mod.SHAPES)), "procedural shape (or give file)",
                     "none"),
        "translate": Key((0.0, 0.0, 0.0), Vector(), "translation, applied last"),
        "rotate_deg": Key((0.0, 0.0, 0.0), Vector(),
                          "Euler angles in degrees, about x then y then z"),
        "scale": Key(1.0, _POS, "uniform scale, applied first"),
        "opacity": Key(_default(Model, "opacity"), _UNIT, "model opacity"),
        "color": Key(None, Vector(element=_UNIT),
                     "linear RGB: replaces a file's surfel colours; a shape's first colour",
                     f"file: its colours; shape: `{_show_value(shapes_mod.DEFAULT_COLOR)}`"),
        "two_sided": Key(_default(Model, "two_sided"), Boolean(),
                         "false: back-facing surfels are culled"),
        "specular": Key(_default(Model, "specular"), _NONNEG, "phong specular weight"),
        "shininess": Key(_default(Model, "shininess"), _POS, "phong exponent"),
        # Shape keys (only with `shape`):
        "size": Key(None, Vector(lengths=(2, 3), element=_POS),
                    "shape size: plane [w, d] (xz plane, normal +y); box [w, h, d]",
                    f"plane `{_show_value(shapes_mod.DEFAULT_PLANE_SIZE)}`, "
                    f"box `{_show_value(shapes_mod.DEFAULT_BOX_SIZE)}`"),
        "radius": Key(shapes_mod.DEFAULT_SPHERE_RADIUS, _POS, "sphere radius"),
        "spacing": Key(None, _POS, "shape surfel spacing (= surfel radius)",
                       f"about {shapes_mod.DEFAULT_SHAPE_SURFELS} surfels per shape"),
        "pattern": Key("none", Choice(("none", *shapes_mod.PATTERNS)),
                       "checker: alternate color / color2 (see dofsplat.scene.shapes)"),
        "color2": Key(shapes_mod.DEFAULT_COLOR2, Vector(element=_UNIT),
                      "second checker colour, linear RGB"),
        "pattern_scale": Key(None, _POS, "checker cell: scene units (plane, box), "
                             "radians (sphere)", "largest extent / 8; sphere pi/8"),
        "seed": Key(0, Number(integer=True, ge=0), "seed of the shape's sampling jitter"),
        # Mesh-file keys (only with a mesh `file`: OBJ, STL, OFF, glTF, PLY with faces):
        "mesh_samples": Key(None, Number(integer=True, ge=1, le=MAX_MESH_SAMPLES),
                            "surfels sampled from a mesh file *(mesh file only)*",
                            "its vertex count, at least 20000"),
        "mesh_sampling": Key("area", Choice(MESH_SAMPLINGS),
                             "area: even area-uniform samples; vertices: one per vertex "
                             "*(mesh file only)*"),
    },
}

#: Sections written as arrays of tables (``[[light]]``, ``[[model]]``).
ARRAY_SECTIONS = ("light", "model")
SECTION_DOCS = {
    "camera": "pinhole camera (view space looks down -z)",
    "lens": "thin lens; absent: pinhole",
    "render": "render settings",
    "light": "array of tables `[[light]]`, used by phong shading",
    "model": "array of tables `[[model]]`: a model file or a procedural shape",
}
#: Model keys that only make sense for a procedural shape, with the shapes that take them.
SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "size": ("plane", "box"),
    "radius": ("sphere",),
    "spacing": tuple(shapes_mod.SHAPES),
    "pattern": tuple(shapes_mod.SHAPES),
    "color2": tuple(shapes_mod.SHAPES),
    "pattern_scale": tuple(shapes_mod.SHAPES),
    "seed": tuple(shapes_mod.SHAPES),
}
SIZE_LENGTHS = {"plane": 2, "box": 3}
#: Model keys that only make sense for a mesh file (see dofsplat.io).
MESH_FILE_KEYS = ("mesh_samples", "mesh_sampling")

# --- loading ------------------------------------------------------------------------------------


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
        raise ctx.error("camera.far", f"must be > camera.near ({_fmt(v['near'])}) "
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
                        f"({', '.join(show(s) for s in shapes_mod.SHAPES)})")
    if "file" in table:
        for key in SHAPE_KEYS:
            if key in table:
                raise ctx.error(f"{prefix}.{key}", "is only valid with 'shape', not 'file'")
        mesh_options = {key.removeprefix("mesh_"): v[key] for key in MESH_FILE_KEYS
                        if key in table}
        surfels = _read_model_file(ctx, v["file"], prefix, mesh_options)
        if v["color"] is not None:
            surfels.color[:] = np.asarray(v["color"], np.float32)
        name = v["name"] or Path(v["file"]).stem
    else:
        for key in MESH_FILE_KEYS:
            if key in table:
                raise ctx.error(f"{prefix}.{key}", "is only valid with a mesh 'file'")
        surfels = _build_shape(ctx, v, table, prefix)
        name = v["name"] or v["shape"]
    surfels = transform_surfels(surfels, v["translate"], v["rotate_deg"], v["scale"])
    return Model(name=name, surfels=surfels, opacity=v["opacity"], two_sided=v["two_sided"],
                 specular=v["specular"], shininess=v["shininess"])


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


def _build_shape(ctx: _Context, v: dict, table: dict, prefix: str) -> Surfels:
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
        return shapes_mod.make_shape(shape, **params)
    except ValueError as err:
        raise ctx.error(prefix, f"cannot build shape {show(shape)}: {err}") from None


# --- transforms --------------------------------------------------------------------------------


def rotation_matrix(rotate_deg: tuple[float, float, float]) -> np.ndarray:
    """R = Rz @ Ry @ Rx: XYZ Euler angles in degrees, applied about x first, then y, then z."""
    ax, ay, az = np.radians(rotate_deg)
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def transform_surfels(
    surfels: Surfels,
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    scale: float = 1.0,
) -> Surfels:
    """Model -> world: p' = R (s p) + t. Normals rotate; radii scale by s, area weights by s^2
    (a uniform scale keeps the partition of unity, so the weights need no recomputation)."""
    r = rotation_matrix(rotate_deg)
    position = (surfels.position * scale) @ r.T + np.asarray(translate, np.float64)
    normal = surfels.normal.astype(np.float64) @ r.T
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    area = None if surfels.area is None else surfels.area * np.float32(scale * scale)
    return Surfels(position, normal, surfels.radius * np.float32(scale), surfels.color.copy(),
                   surfels.alpha.copy(), area)


# --- CLI overrides -----------------------------------------------------------------------------

#: Override name -> (scene attribute, schema section, key).
OVERRIDES: dict[str, tuple[str, str, str]] = {
    "width": ("camera", "camera", "width"),
    "height": ("camera", "camera", "height"),
    "aperture_radius": ("lens", "lens", "aperture_radius"),
    "focus_distance": ("lens", "lens", "focus_distance"),
    "kappa": ("lens", "lens", "kappa"),
    "method": ("render", "render", "method"),
    "samples": ("render", "render", "samples"),
    "layers": ("render", "render", "layers"),
    "prefilter_variance": ("render", "render", "prefilter_variance"),
    "kernel": ("render", "render", "kernel"),
    "shading": ("render", "render", "shading"),
    "lod": ("render", "render", "lod"),
    "lod_bias": ("render", "render", "lod_bias"),
    "lod_footprint_px": ("render", "render", "lod_footprint_px"),
    "depth_range_scale": ("render", "render", "depth_range_scale"),
    "accumulation_precision": ("render", "render", "accumulation_precision"),
}


def apply_overrides(scene: Scene, **overrides: Any) -> Scene:
    """A new Scene with the given settings replaced (e.g. from the command line), validated by
    the scene file's own checks. A value of ``None`` means "not given" and is skipped."""
    source = "override"
    changes: dict[str, dict[str, Any]] = {}
    for name, value in overrides.items():
        if name not in OVERRIDES:
            hint = difflib.get_close_matches(name, list(OVERRIDES), n=1)
            suggestion = f" (did you mean '{hint[0]}'?)" if hint else ""
            raise DofsplatError(f"{source}: unknown override '{name}'{suggestion}")
        if value is None:
            continue
        attr, section, key = OVERRIDES[name]
        try:
            checked = SCHEMA[section][key].check(value)
        except Invalid as err:
            raise DofsplatError(f"{source}: '{name}' {err.message}") from None
        changes.setdefault(attr, {})[key] = checked
    parts = {attr: dataclasses.replace(getattr(scene, attr), **kv) for attr, kv in changes.items()}
    return dataclasses.replace(scene, lights=list(scene.lights), models=list(scene.models),
                               **parts)


# --- documentation -----------------------------------------------------------------------------


def _show_default(key: Key) -> str:
    """Literal defaults in code font; described ones (``default_doc``) as prose."""
    return key.default_doc if key.default_doc is not None else f"`{_show_value(key.default)}`"


def schema_markdown() -> str:
    """The scene schema as a Markdown table (for the README), generated from ``SCHEMA``."""
    lines = ["| Key | Type | Default | Meaning |", "|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        header = f"[[{section}]]" if section in ARRAY_SECTIONS else f"[{section}]"
        lines.append(f"| **`{header}`** | | | {SECTION_DOCS[section]} |")
        for name, key in keys.items():
            meaning = key.doc.replace("|", "\\|")
            if section == "model" and name in SHAPE_KEYS:
                meaning += " *(shape only)*"
            lines.append(f"| `{section}.{name}` | {key.check.describe()} | "
                         f"{_show_default(key)} | {meaning} |")
    return "\n".join(lines) + "\n"

