"""Scene models -> the per-splat arrays the GL passes and the NumPy reference consume.

One splat is 15 float32: position (local: world minus the scene anchor), the two tangent axes
scaled by the reconstruction sigmas (V^r = [u v][u v]^T, so elliptical LOD nodes fit the same
layout), linear colour, opacity (surfel alpha times model opacity), area weight and the
isotropic LOD blur variance of a coarse node (0 for a surfel).
"""

from dataclasses import dataclass

import numpy as np

from dofsplat.constants import SIGMA_PER_RADIUS
from dofsplat.lod import Hierarchy, load_or_build
from dofsplat.scene import Model, Scene
from dofsplat.surfels import Surfels, tangent_frame

SPLAT_FIELDS = (
    ("position", 3),
    ("axis_u", 3),
    ("axis_v", 3),
    ("color", 3),
    ("opacity", 1),
    ("area", 1),
    ("lod_variance", 1),
)
SPLAT_FLOATS = sum(width for _, width in SPLAT_FIELDS)
SPLAT_DTYPE = np.dtype([(name, np.float32, (width,)) for name, width in SPLAT_FIELDS])


@dataclass
class ModelRange:
    """The splat records of one model: ``first`` and ``count`` in the splat array, its
    material, and its LOD hierarchy (whose node i is record ``first + i``) when LOD is on."""

    first: int
    count: int
    model: Model
    hierarchy: Hierarchy | None = None

    @property
    def level0_count(self) -> int:
        """The model's surfels: its first records (a hierarchy stores level 0 first)."""
        return self.count if self.hierarchy is None else int(self.hierarchy.level_offsets[1])


@dataclass
class SplatSet:
    anchor: np.ndarray  # (3,) float64 world position that local coordinates are relative to
    splats: np.ndarray  # structured array of SPLAT_DTYPE
    ranges: list[ModelRange]

    def __len__(self) -> int:
        return len(self.splats)


#: Surfels per batch when building their records: keeps the float64 temporaries of the tangent
#: frames at a few MB, in cache (10^7 surfels: 2.2 s instead of 3.6 s, and no 240 MB arrays).
RECORD_BATCH = 1 << 18


def surfel_splats(surfels: Surfels, anchor: np.ndarray, opacity: float = 1.0) -> np.ndarray:
    """Splat records for isotropic surfels."""
    out = np.zeros(len(surfels), SPLAT_DTYPE)
    for start in range(0, len(surfels), RECORD_BATCH):
        part = slice(start, start + RECORD_BATCH)
        rows = out[part]  # a view: filling its fields fills ``out``
        sigma = (SIGMA_PER_RADIUS * surfels.radius[part].astype(np.float64))[:, None]
        t1, t2 = tangent_frame(surfels.normal[part])
        rows["position"] = surfels.position[part] - anchor
        rows["axis_u"] = t1 * sigma
        rows["axis_v"] = t2 * sigma
        rows["color"] = surfels.color[part]
        rows["opacity"] = (surfels.alpha[part] * opacity)[:, None]
        if surfels.area is not None:
            rows["area"] = surfels.area[part, None]
    return out


def hierarchy_splats(h: Hierarchy, anchor: np.ndarray, opacity: float = 1.0) -> np.ndarray:
    """Splat records for every node of every level of a hierarchy."""
    out = np.zeros(len(h), SPLAT_DTYPE)
    out["position"] = h.position - anchor
    out["axis_u"] = h.axis_u
    out["axis_v"] = h.axis_v
    out["color"] = h.color
    out["opacity"] = (h.alpha * opacity)[:, None]
    out["area"] = h.area[:, None]
    out["lod_variance"] = h.lod_variance[:, None]
    return out


def scene_splats(scene: Scene, lod: bool | None = None) -> SplatSet:
    """The splat records of every model: its surfels, or with ``lod`` (default: the scene's
    setting) all nodes of its hierarchy, level 0 first."""
    lod = scene.render.lod if lod is None else lod
    lo, hi = scene.bounds()
    anchor = 0.5 * (lo + hi)
    parts, ranges, first = [], [], 0
    for model in scene.models:
        if lod:
            h = load_or_build(model.surfels)
            parts.append(hierarchy_splats(h, anchor, model.opacity))
        else:
            h = None
            parts.append(surfel_splats(model.surfels, anchor, model.opacity))
        ranges.append(ModelRange(first, len(parts[-1]), model, h))
        first += len(parts[-1])
    if len(parts) == 1:
        splats = parts[0]  # no copy of a single model's records (600 MB at 10^7 surfels)
    else:
        splats = np.concatenate(parts) if parts else np.zeros(0, SPLAT_DTYPE)
    return SplatSet(anchor, splats, ranges)
