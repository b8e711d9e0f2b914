"""Scene models -> the per-splat arrays the GL passes and the NumPy reference consume.

One splat is 14 float32: position (local: world minus the scene anchor), the two tangent axes
scaled by the reconstruction sigmas (V^r = [u v][u v]^T, so elliptical LOD nodes fit the same
layout), linear colour, opacity (surfel alpha times model opacity) and area weight.
"""

from dataclasses import dataclass

import numpy as np

from dofsplat.constants import SIGMA_PER_RADIUS
from dofsplat.scene import Model, Scene
from dofsplat.surfels import Surfels

SPLAT_FIELDS = (
    ("position", 3),
    ("axis_u", 3),
    ("axis_v", 3),
    ("color", 3),
    ("opacity", 1),
    ("area", 1),
)
SPLAT_FLOATS = sum(width for _, width in SPLAT_FIELDS)
SPLAT_DTYPE = np.dtype([(name, np.float32, (width,)) for name, width in SPLAT_FIELDS])


@dataclass
class ModelRange:
    """The splats of one model: ``first`` and ``count`` in the splat array, and its material."""

    first: int
    count: int
    model: Model


@dataclass
class SplatSet:
    anchor: np.ndarray  # (3,) float64 world position that local coordinates are relative to
    splats: np.ndarray  # structured array of SPLAT_DTYPE
    ranges: list[ModelRange]

    def __len__(self) -> int:
        return len(self.splats)


def tangent_frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (t1, t2) per normal with t1 x t2 = n (vectorised, no singularity:
    the helper axis is the one least aligned with n)."""
    n = np.asarray(normal, np.float64)
    helper = np.zeros_like(n)
    helper[np.arange(len(n)), np.argmin(np.abs(n), axis=1)] = 1.0
    t1 = np.cross(helper, n)
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    t2 = np.cross(n, t1)
    return t1, t2


def surfel_splats(surfels: Surfels, anchor: np.ndarray, opacity: float = 1.0) -> np.ndarray:
    """Splat records for isotropic surfels."""
    out = np.zeros(len(surfels), SPLAT_DTYPE)
    sigma = (SIGMA_PER_RADIUS * surfels.radius.astype(np.float64))[:, None]
    t1, t2 = tangent_frame(surfels.normal)
    out["position"] = surfels.position - anchor
    out["axis_u"] = t1 * sigma
    out["axis_v"] = t2 * sigma
    out["color"] = surfels.color
    out["opacity"] = (surfels.alpha * opacity)[:, None]
    area = surfels.area if surfels.area is not None else np.zeros(len(surfels))
    out["area"] = area[:, None]
    return out


def scene_splats(scene: Scene) -> SplatSet:
    lo, hi = scene.bounds()
    anchor = 0.5 * (lo + hi)
    parts, ranges, first = [], [], 0
    for model in scene.models:
        parts.append(surfel_splats(model.surfels, anchor, model.opacity))
        ranges.append(ModelRange(first, len(model.surfels), model))
        first += len(model.surfels)
    splats = np.concatenate(parts) if parts else np.zeros(0, SPLAT_DTYPE)
    return SplatSet(anchor, splats, ranges)
