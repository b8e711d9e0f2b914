"""Scenes: camera, lens, render settings, lights and models, loaded from a TOML file.

This module holds the Scene dataclasses; its modules, by job: ``camera`` (camera, lens, CoC),
``validators`` (checks of single values), ``schema`` (every key: check, default, meaning),
``loading`` (``load_scene``), ``transforms`` (model to world), ``overrides`` (settings replaced
after loading), ``flags`` (those overrides as command-line flags), ``schema_doc`` (the table
of docs/inputs.md); ``config`` gathers the public names of the scene file's API.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dofsplat.constants import (
    DEFAULT_ACCUM_SAMPLES,
    DEFAULT_LOD_BIAS,
    DEFAULT_LOD_FOOTPRINT_PX,
    DEFAULT_PREFILTER_VARIANCE,
)
from dofsplat.scene.camera import Camera, Lens
from dofsplat.surfels import Surfels

METHODS = ("splat", "accum", "postfilter")
SHADINGS = ("unlit", "phong")
#: Storage of the layers' colour and coverage sums (the (sum rho c, sum rho) targets).
ACCUMULATION_PRECISIONS = ("float32", "float16")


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


@dataclass
class Model:
    """One model's surfels, already transformed to world space, with its material."""

    name: str
    surfels: Surfels
    opacity: float = 1.0
    two_sided: bool = False  # False: back-facing surfels are culled
    specular: float = 0.0  # Phong specular weight
    shininess: float = 32.0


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
        return sum(len(m.surfels) for m in self.models)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space axis-aligned bounds of all surfel centres."""
        pts = [m.surfels.position for m in self.models if len(m.surfels)]
        if not pts:
            return np.zeros(3), np.zeros(3)
        return (np.min([p.min(axis=0) for p in pts], axis=0),
                np.max([p.max(axis=0) for p in pts], axis=0))
