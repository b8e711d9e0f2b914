"""Scene models -> the per-splat arrays the GL passes and the NumPy reference consume.

One splat is 19 float32: position (local: world minus the scene anchor), the two tangent axes
scaled by the reconstruction sigmas (V^r = [u v][u v]^T, so elliptical LOD nodes fit the same
layout), a third axis (0 for a surfel; a capture's Gaussian has the covariance
[u v w][u v w]^T, its axes the columns of R diag(scale)), linear colour, opacity (surfel alpha
or Gaussian opacity, times model opacity), area weight, the isotropic LOD blur variance of a
coarse node (0 for a surfel) and the plane deviation (scene units: how far the surfel's
neighbours, or a node's surfels, lie off its tangent plane; ``surfels.area.plane_deviation``;
0 for a capture's Gaussian), which widens the layer peel's tangent-plane range.

A capture's colours are view-dependent: its records' colour is 0 and its spherical-harmonic
coefficients travel beside the records (``SplatSet.sh``, row i for record i), evaluated per view
by the setup stage.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from dofsplat.captures import Capture
from dofsplat.captures.rotation import quaternion_to_matrix
from dofsplat.captures.sh import padded_sh
from dofsplat.constants import SIGMA_PER_RADIUS
from dofsplat.lod import Hierarchy, load_or_build
from dofsplat.scene import Model, Scene
from dofsplat.surfels import Surfels, tangent_frame

SPLAT_FIELDS = (
    ("position", 3),
    ("axis_u", 3),
    ("axis_v", 3),
    ("axis_w", 3),
    ("color", 3),
    ("opacity", 1),
    ("area", 1),
    ("lod_variance", 1),
    ("deviation", 1),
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
    #: (N, K, 3) float32 SH coefficients of every record (captures), or None (surfels)
    sh: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.splats)

    @cached_property
    def _axis_lengths(self) -> np.ndarray:
        """(N, 3) float64 per record, the lengths of its three axes (scene units), ascending."""
        axes = np.stack([np.linalg.norm(self.splats[k].astype(np.float64), axis=1)
                         for k in ("axis_u", "axis_v", "axis_w")], axis=1)
        axes.sort(axis=1)
        return axes

    @cached_property
    def footprint_sigma(self) -> np.ndarray:
        """(N,) float64 per record, the geometric mean of its two longest axes (scene units): the
        sigma of its footprint seen face-on, which a view only divides by depth (a blurred alpha
        view's slab cut takes its median, each view, over up to 10^7 records)."""
        return np.sqrt(self._axis_lengths[:, 1] * self._axis_lengths[:, 2])

    @cached_property
    def longest_sigma(self) -> np.ndarray:
        """(N,) float64 per record, its longest axis (scene units): what bounds its footprint."""
        return self._axis_lengths[:, 2]


#: Surfels per batch when building their records: keeps the float64 temporaries of the tangent
#: frames at a few MB, in cache (10^7 surfels: 2.2 s instead of 3.6 s, and no 240 MB arrays).
RECORD_BATCH = 1 << 18


def surfel_splats(surfels: Surfels, anchor: np.ndarray, opacity: float = 1.0) -> np.ndarray:
    """Splat records for isotropic surfels."""
    out = np.zeros(len(surfels), SPLAT_DTYPE)
    deviation = surfels.plane_deviation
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
        rows["deviation"] = deviation[part, None]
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
    out["deviation"] = h.deviation[:, None]
    return out


def capture_splats(capture: Capture, anchor: np.ndarray, opacity: float = 1.0) -> np.ndarray:
    """Splat records for a capture's Gaussians: axes u, v, w the columns of R diag(scale)."""
    out = np.zeros(len(capture), SPLAT_DTYPE)
    for start in range(0, len(capture), RECORD_BATCH):
        part = slice(start, start + RECORD_BATCH)
        rows = out[part]
        axes = quaternion_to_matrix(capture.rotation[part]) * capture.scale[part, None, :]
        rows["position"] = capture.position[part] - anchor
        for k, name in enumerate(("axis_u", "axis_v", "axis_w")):
            rows[name] = axes[:, :, k]
        rows["opacity"] = (capture.opacity[part] * opacity)[:, None]
    return out


def scene_splats(scene: Scene, lod: bool | None = None) -> SplatSet:
    """The splat records of every model: its surfels, or with ``lod`` (default: the scene's
    setting) all nodes of its hierarchy, level 0 first; a capture's Gaussians (no LOD), their
    SH coefficients in ``sh``. A scene mixing captures and surfels is refused
    (:meth:`Scene.compositing`)."""
    lod = scene.render.lod if lod is None else lod
    scene.compositing()  # a one-line error for a mix of captures and surfels
    lo, hi = scene.bounds()
    anchor = 0.5 * (lo + hi)
    captures = [m.capture for m in scene.models if m.capture is not None]
    if captures:
        return _capture_set(scene, captures, anchor)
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


def _capture_set(scene: Scene, captures: list[Capture], anchor: np.ndarray) -> SplatSet:
    """The records of a scene of captures, their coefficients padded with zeros (which add
    nothing) to the highest degree among them."""
    count = max(c.sh.shape[1] for c in captures)
    sh = [padded_sh(c.sh, count) for c in captures]
    parts, ranges, first = [], [], 0
    for model in scene.models:
        parts.append(capture_splats(model.capture, anchor, model.opacity))
        ranges.append(ModelRange(first, len(parts[-1]), model))
        first += len(parts[-1])
    if len(parts) == 1:
        return SplatSet(anchor, parts[0], ranges, sh[0])
    return SplatSet(anchor, np.concatenate(parts), ranges, np.concatenate(sh))
