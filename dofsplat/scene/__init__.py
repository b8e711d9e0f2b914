"""Scenes: camera, lens, render settings, lights and models, loaded from a TOML file.

This module holds the Scene dataclasses; its modules, by job: ``camera`` (camera, lens, CoC),
``validators`` (checks of single values), ``schema`` (every key: check, default, meaning),
``loading`` (``load_scene``), ``transforms`` (model to world), ``overrides`` (settings replaced
after loading), ``flags`` (those overrides as command-line flags), ``schema_doc`` (the table
of docs/inputs.md); ``config`` gathers the public names of the scene file's API.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dofsplat.captures import Capture
from dofsplat.constants import (
    DEFAULT_ACCUM_SAMPLES,
    DEFAULT_LOD_BIAS,
    DEFAULT_LOD_FOOTPRINT_PX,
    DEFAULT_PREFILTER_VARIANCE,
)
from dofsplat.errors import DofsplatError
from dofsplat.scene.camera import Camera, Lens
from dofsplat.surfels import Surfels

METHODS = ("splat", "accum", "postfilter")
SHADINGS = ("unlit", "phong")
#: Storage of the layers' colour and coverage sums (the (sum rho c, sum rho) targets).
ACCUMULATION_PRECISIONS = ("float32", "float16")
#: How a view's splats become pixels: "surface" (the layered surface resolve of surfels) or
#: "alpha" (sorted front-to-back alpha compositing, the captures' own model).
COMPOSITINGS = ("surface", "alpha")


@dataclass(frozen=True)
class Light:
    """A point light (``position`` set) or a directional light (``direction`` set, towards
    which the light travels). Colour is linear RGB, scaled by ``intensity``."""

    position: tuple[float, float, float] | None = None
    direction: tuple[float, float, float] | None = None
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0


@dataclass(frozen=True)
class RenderSettings:
    shading: str = "unlit"
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    method: str = "splat"
    samples: int = DEFAULT_ACCUM_SAMPLES  # lens samples of method "accum"
    layers: int | None = None  # None: as many as the scene requires (see gl.renderer)
    prefilter_variance: float = DEFAULT_PREFILTER_VARIANCE  # px^2
    ambient: float = 0.1  # Phong ambient term, times the surfel colour
    lod: bool = True  # level of detail driven by the blur (dofsplat.lod)
    #: One of dofsplat.constants.KERNELS: the lens's disc or a Gaussian of its variance.
    kernel: str = "disc"
    lod_bias: float = DEFAULT_LOD_BIAS  # LOD blur allowed, as a fraction of the view's variance
    lod_footprint_px: float = DEFAULT_LOD_FOOTPRINT_PX  # LOD allowed where a node is this small
    #: Multiplies every splat's same-surface depth range (epsilon, DESIGN §3 and §6).
    depth_range_scale: float = 1.0
    #: One of ACCUMULATION_PRECISIONS; depth, opacity and range sums stay float32 regardless.
    accumulation_precision: str = "float32"
    #: One of COMPOSITINGS; None: by model kind (:meth:`Scene.compositing`).
    compositing: str | None = None
    #: A blurred opaque view weights the splats hidden behind a nearer, less blurred surface by
    #: their visibility from the lens (dofsplat.pipeline.uses_lens_visibility).
    lens_visibility: bool = True


@dataclass(frozen=True)
class ShapeSource:
    """The analytic description of a procedural model (``shape`` in the scene file), kept
    beside its surfels so that an independent renderer (dofsplat.bench.raytrace) can trace the
    exact shape: ``params`` are the keywords given to dofsplat.surfels.shapes.make_shape (absent
    ones take the shape's defaults); the transform is the model's, p' = R (s p) + t."""

    shape: str
    params: dict[str, Any]
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float = 1.0


@dataclass
class Model:
    """One model's surfels, or (``surfels`` None) its Gaussian-splat capture, already
    transformed to world space, with its material."""

    name: str
    surfels: Surfels | None
    opacity: float = 1.0
    two_sided: bool = False  # False: back-facing surfels are culled
    specular: float = 0.0  # Phong specular weight
    shininess: float = 32.0
    capture: Capture | None = None
    #: How a procedural shape was built (None for model files and captures).
    source: ShapeSource | None = None

    def __post_init__(self) -> None:
        if (self.surfels is None) == (self.capture is None):
            raise ValueError(f"model {self.name!r}: give surfels or a capture (one of them)")

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) world positions of its surfels or Gaussians."""
        return self.capture.position if self.capture is not None else self.surfels.position

    @property
    def splat_count(self) -> int:
        return len(self.positions)


@dataclass
class Scene:
    camera: Camera = field(default_factory=Camera)
    lens: Lens = field(default_factory=Lens)
    render: RenderSettings = field(default_factory=RenderSettings)
    lights: list[Light] = field(default_factory=list)
    models: list[Model] = field(default_factory=list)
    path: Path | None = None

    @property
    def surfel_count(self) -> int:
        """Surfels and Gaussians of every model."""
        return sum(m.splat_count for m in self.models)

    def compositing(self) -> str:
        """``render.compositing``, or by model kind where it is not set: "alpha" for captures,
        "surface" for surfels. A one-line DofsplatError for a scene mixing the two kinds (they
        cannot be composited together yet) and for captures in "surface" mode (they carry no
        area weights for its resolve)."""
        captures = [m.name for m in self.models if m.capture is not None]
        surfels = [m.name for m in self.models if m.capture is None]
        if captures and surfels:
            raise DofsplatError(f"{self.path or 'scene'}: capture model '{captures[0]}' and "
                                f"surfel model '{surfels[0]}' cannot be composited together "
                                "yet (render captures and surfels in separate scenes)")
        chosen = self.render.compositing or ("alpha" if captures else "surface")
        if captures and chosen != "alpha":
            raise DofsplatError(f"{self.path or 'scene'}: capture model '{captures[0]}' renders "
                                "with render.compositing = \"alpha\" only (not \"surface\")")
        return chosen

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space axis-aligned bounds of all surfel and Gaussian centres."""
        pts = [m.positions for m in self.models if m.splat_count]
        if not pts:
            return np.zeros(3), np.zeros(3)
        return (np.min([p.min(axis=0) for p in pts], axis=0),
                np.max([p.max(axis=0) for p in pts], axis=0))
