"""The scene schema (DESIGN §2), written once as data: every section, key, type, bound, default
and one-line meaning. Loading (:mod:`dofsplat.scene.loading`), the overrides of the command line
and the viewer (:mod:`dofsplat.scene.overrides`) and the table of docs/inputs.md
(:mod:`dofsplat.scene.schema_doc`) all read it, so a default or a bound cannot drift between
them. The defaults themselves are taken from the dataclasses (``Camera``, ``Lens``,
``RenderSettings``, ``Light``, ``Model``) and from :mod:`dofsplat.surfels.shapes`, never retyped
here.
"""

import dataclasses
from dataclasses import dataclass
from typing import Any

from dofsplat.constants import KERNELS, MAX_LAYERS
from dofsplat.io import MAX_MESH_SAMPLES, MESH_SAMPLINGS
from dofsplat.scene import (
    ACCUMULATION_PRECISIONS,
    COMPOSITINGS,
    METHODS,
    SHADINGS,
    Light,
    Model,
    RenderSettings,
)
from dofsplat.scene.camera import Camera, Lens
from dofsplat.scene.validators import (
    Boolean,
    Choice,
    Number,
    String,
    Validator,
    Vector,
    toml_literal,
)
from dofsplat.surfels import shapes

#: Largest image side accepted (keeps a typo from asking for a gigantic framebuffer).
MAX_IMAGE_SIZE = 16384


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
        "lens_visibility": Key(_RENDER.lens_visibility, Boolean(),
                               "method splat, surfels: weight the light of surfaces "
                               "hidden behind a nearer one by how much of the lens sees them "
                               "(false: the layers composite it as it is)"),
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
        "compositing": Key(_RENDER.compositing, Choice(COMPOSITINGS),
                           "surface: the layered surface resolve; alpha: splats sorted by depth "
                           "and alpha-composited front to back (captures)",
                           "by model kind: captures alpha, surfels surface"),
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
        "file": Key(None, String(), "model file (surfel PLY, mesh, PCD point cloud, 3DGS/2DGS "
                    "PLY or .splat capture; see dofsplat.io), relative to the scene file (or "
                    "give shape)", "none"),
        "shape": Key(None, Choice(tuple(shapes.SHAPES)), "procedural shape (or give file)",
                     "none"),
        "translate": Key((0.0, 0.0, 0.0), Vector(), "translation, applied last"),
        "rotate_deg": Key((0.0, 0.0, 0.0), Vector(),
                          "Euler angles in degrees, about x then y then z"),
        "scale": Key(1.0, _POS, "uniform scale, applied first"),
        "opacity": Key(_default(Model, "opacity"), _UNIT, "model opacity"),
        "color": Key(None, Vector(element=_UNIT),
                     "linear RGB: replaces a file's surfel colours (a capture's view-dependent "
                     "colours: one flat colour); a shape's first colour",
                     f"file: its colours; shape: `{toml_literal(shapes.DEFAULT_COLOR)}`"),
        "two_sided": Key(_default(Model, "two_sided"), Boolean(),
                         "false: back-facing surfels are culled"),
        "specular": Key(_default(Model, "specular"), _NONNEG, "phong specular weight"),
        "shininess": Key(_default(Model, "shininess"), _POS, "phong exponent"),
        # Shape keys (only with `shape`):
        "size": Key(None, Vector(lengths=(2, 3), element=_POS),
                    "shape size: plane [w, d] (xz plane, normal +y); box [w, h, d]",
                    f"plane `{toml_literal(shapes.DEFAULT_PLANE_SIZE)}`, "
                    f"box `{toml_literal(shapes.DEFAULT_BOX_SIZE)}`"),
        "radius": Key(shapes.DEFAULT_SPHERE_RADIUS, _POS, "sphere radius"),
        "spacing": Key(None, _POS, "shape surfel spacing (= surfel radius)",
                       f"about {shapes.DEFAULT_SHAPE_SURFELS} surfels per shape"),
        "pattern": Key("none", Choice(("none", *shapes.PATTERNS)),
                       "checker: alternate color / color2 (see dofsplat.surfels.shapes)"),
        "color2": Key(shapes.DEFAULT_COLOR2, Vector(element=_UNIT),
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
    "spacing": tuple(shapes.SHAPES),
    "pattern": tuple(shapes.SHAPES),
    "color2": tuple(shapes.SHAPES),
    "pattern_scale": tuple(shapes.SHAPES),
    "seed": tuple(shapes.SHAPES),
}
SIZE_LENGTHS = {"plane": 2, "box": 3}
#: Model keys that only make sense for a mesh file (see dofsplat.io).
MESH_FILE_KEYS = ("mesh_samples", "mesh_sampling")


def default_text(key: Key, code_mark: str = "`") -> str:
    """A key's default for the docs and the command-line help: a literal default as written in
    TOML, between ``code_mark``s (Markdown code font; "" for plain text); a described one
    (``default_doc``) as prose."""
    if key.default_doc is not None:
        return key.default_doc
    return f"{code_mark}{toml_literal(key.default)}{code_mark}"
