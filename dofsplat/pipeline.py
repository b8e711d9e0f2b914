"""Decisions shared by the GL renderer and the NumPy reference: which views a method renders and
how many surface layers a view needs ("compute only what the scene requires")."""

from dataclasses import dataclass, replace

import numpy as np

from dofsplat.constants import (
    ALPHA_SHARP_FOOTPRINTS,
    ALPHA_SLAB_COCS,
    ALPHA_SLAB_GAP_COCS,
    DEFAULT_LAYER_CAP,
    KERNEL_CUTOFF_SIGMA,
    LENS_VISIBILITY_FOOTPRINT_PX,
    OPAQUE_BLURRED_LAYERS,
    PINHOLE_LAYERS,
    POSTFILTER_MAX_RADIUS_PX,
    POSTFILTER_MIN_RADIUS_PX,
)
from dofsplat.lod import node_levels, select_nodes
from dofsplat.scene import Model, Scene
from dofsplat.splats import SplatSet
from dofsplat.view import View, lens_samples, make_view


def scene_is_opaque(scene: Scene) -> bool:
    return all(
        m.opacity >= 1.0 and m.capture is None
        and (len(m.surfels) == 0 or float(m.surfels.alpha.min()) >= 1.0)
        for m in scene.models
    )


def layer_budget(scene: Scene, blurred: bool) -> int:
    """Surface layers to peel for one view: ``render.layers`` when the user set it; otherwise,
    for an opaque scene, PINHOLE_LAYERS without CoC blur (the front surface, and behind its
    silhouettes' fringes the surface they partly cover) and OPAQUE_BLURRED_LAYERS with it
    (``blurred``: ``View.blurred``), and DEFAULT_LAYER_CAP where something is transparent.
    Peeling stops earlier when a layer comes out empty."""
    if scene.render.layers is not None:
        return scene.render.layers
    if not scene_is_opaque(scene):
        return DEFAULT_LAYER_CAP
    return OPAQUE_BLURRED_LAYERS if blurred else PINHOLE_LAYERS


def unbounded_last_layer(scene: Scene) -> bool:
    """Whether a view's last layer takes every fragment behind the ones before it, without a
    visibility pass of its own: the automatic budget of an opaque scene. In a pinhole view the
    second layer only shows through the anti-aliasing fringe of the first layer's silhouettes;
    under blur the layers in front take the blurred fringes. Either way what lies behind is one
    surface in nearly every pixel (a stack of several there shows its coverage-weighted mean),
    so bounding it would cost a visibility pass for the same image (constants: PINHOLE_LAYERS,
    OPAQUE_BLURRED_LAYERS)."""
    return scene.render.layers is None and scene_is_opaque(scene)


def uses_lens_visibility(scene: Scene, blurred: bool) -> bool:
    """Whether a view of ``scene`` (``blurred``: ``View.blurred``) weights its hidden splats
    by their visibility from the lens (``render.lens_visibility``;
    dofsplat.reference.lens_visibility): a blurred view (method "splat") of surfels (captures
    composite by alpha). A transparent surface in front stops its opacity's share of the
    light."""
    return (scene.render.lens_visibility and blurred
            and all(m.capture is None for m in scene.models))


def pinhole_of(view: View) -> View:
    """The view without its CoC blur: the same camera, lens centre and draw list."""
    return replace(view, coc_per_inverse_depth=0.0)


def pinhole_front_view(view: View) -> View:
    """The view whose first layer a blurred view's lens-visibility weight samples: its pinhole
    view, drawn (with LOD) down to LENS_VISIBILITY_FOOTPRINT_PX, at the geometric same-surface
    range (render.depth_range_scale 1): what lies just behind a surface is judged by that
    surface's extent, not by the user's epsilon (a tiny one made a sphere's front a sliver and
    hid the sphere behind it)."""
    return replace(pinhole_of(view), depth_range_scale=1.0,
                   lod_footprint_px=max(view.lod_footprint_px, LENS_VISIBILITY_FOOTPRINT_PX))


def method_views(scene: Scene, anchor: np.ndarray, method: str, samples: int) -> list[View]:
    """The views a method averages: the centre view with CoC blur for "splat" (and the pinhole
    view under "postfilter"), ``samples`` sheared lens-sample views for "accum"."""
    if method == "accum" and scene.lens.aperture_radius > 0.0:
        offsets = lens_samples(samples) * scene.lens.aperture_radius
        return [make_view(scene, anchor, tuple(o), with_coc=False) for o in offsets]
    return [make_view(scene, anchor, with_coc=method == "splat")]


@dataclass
class DrawRange:
    """One model's share of a draw list: ``count`` indices from ``first``."""

    first: int
    count: int
    model: Model


@dataclass
class DrawList:
    """The splat records a view draws (indices into ``SplatSet.splats``), grouped by model."""

    indices: np.ndarray  # uint32
    ranges: list[DrawRange]
    splats_per_level: list[int]


def draw_list(splat_set: SplatSet, view: View) -> DrawList:
    """Level 0 of every model, or (where the view asks for LOD and the model has a hierarchy)
    the top-down cut chosen by ``dofsplat.lod.select_nodes``, less the nodes that cannot reach
    the image."""
    parts, ranges, first = [], [], 0
    per_level = np.zeros(0, np.int64)
    for r in splat_set.ranges:
        h = r.hierarchy
        if h is not None and view.lod_bias is not None:
            local = select_nodes(h, view, splat_set.anchor, view.lod_bias)
            counts = np.bincount(node_levels(h, local), minlength=h.levels)
        else:
            local = np.arange(r.level0_count)
            counts = np.array([r.level0_count])
        parts.append((local + r.first).astype(np.uint32))
        ranges.append(DrawRange(first, len(local), r.model))
        first += len(local)
        size = max(len(per_level), len(counts))
        per_level = np.pad(per_level, (0, size - len(per_level)))
        per_level[: len(counts)] += counts
    indices = np.concatenate(parts) if parts else np.zeros(0, np.uint32)
    return DrawList(indices, ranges, [int(c) for c in per_level])


def depth_order(splat_set: SplatSet, indices: np.ndarray, view: View) -> np.ndarray:
    """The records of a draw list (``indices``) that lie between the view's near and far
    depths, nearest centre view depth first: the order alpha compositing draws them in (the
    GPU's draw list and the NumPy twin's alike). Stable: ties keep their draw-list order."""
    depth = _view_depths(splat_set, indices, view)
    keep = (depth >= view.near) & (depth <= view.far)
    return indices[keep][np.argsort(depth[keep], kind="stable")]


def _view_depths(splat_set: SplatSet, indices: np.ndarray, view: View) -> np.ndarray:
    m = view.view_from_local
    position = splat_set.splats["position"][indices].astype(np.float64)
    return -(position @ m[2, :3] + m[2, 3])


def _eye_positions(splat_set: SplatSet, indices: np.ndarray, view: View) -> np.ndarray:
    """(N, 3) float64 view-space positions (the view depth is -z)."""
    m = view.view_from_local
    return splat_set.splats["position"][indices].astype(np.float64) @ m[:3, :3].T + m[:3, 3]


@dataclass
class AlphaSlabs:
    """How a blurred alpha view composites its sorted draw list: as segments of consecutive
    entries, ``starts[i]`` to ``starts[i + 1]`` (the last ends at the list's end). A segment
    with ``summed[i]`` is one depth slab, composited as one pinhole image blurred by its CoC
    discs; otherwise a run of sharp splats, each composited "over" on its own.
    ``coc_px_max[i]``: the largest CoC radius (px) of the segment's splats, the reach of a
    slab's gather (POSTFILTER_MIN_RADIUS_PX to POSTFILTER_MAX_RADIUS_PX). ``bounds_px[i]``:
    (x0, y0, x1, y1), GL pixel coordinates, a box that holds every unblurred footprint of the
    segment's splats (segment_footprint_bounds_px()): outside it, grown by its reach, a
    slab's pinhole image and so its gather are empty."""

    starts: np.ndarray  # int64, ascending, from 0
    summed: np.ndarray  # bool, one per segment
    coc_px_max: np.ndarray  # float64, one per segment
    bounds_px: np.ndarray  # (segments, 4) float64

    @property
    def guard_px(self) -> int:
        """The band (px, each side) by which a slab's pinhole image extends past the viewport:
        the reach of the largest slab's discs, so that what lies just outside the frame blurs
        into it as the lens has it (0 without slabs)."""
        reach = self.coc_px_max[self.summed]
        return int(np.ceil(reach.max() + 0.5)) if len(reach) else 0

    def segments(self, total: int) -> list[tuple[int, int, bool]]:
        """(first, count, summed) of each segment of a list of ``total`` entries."""
        if len(self.starts) == 0:
            return []
        ends = np.r_[self.starts[1:], total]
        return [(int(a), int(b - a), bool(s))
                for a, b, s in zip(self.starts, ends, self.summed, strict=True)]

    def slab_of(self, total: int) -> np.ndarray:
        """Per entry, the index of its segment, and -1 for the entries of sharp runs."""
        counts = np.diff(np.r_[self.starts, total])
        ids = np.repeat(np.arange(len(self.starts)), counts)
        return np.where(np.repeat(self.summed, counts), ids, -1)


#: segment_footprint_bounds_px() adds this margin (px) to a footprint's bound.
FOOTPRINT_BOUND_MARGIN_PX = 2.0


def segment_footprint_bounds_px(splat_set: SplatSet, order: np.ndarray, eye: np.ndarray,
                                starts: np.ndarray, view: View) -> np.ndarray:
    """(segments, 4), per segment of ``order`` from ``starts`` on, (x0, y0, x1, y1) in GL pixel
    coordinates: a box around its entries' unblurred screen footprints, each its centre plus
    KERNEL_CUTOFF_SIGMA times the largest sigma its projection can have and the prefilter's,
    plus FOOTPRINT_BOUND_MARGIN_PX. ``eye``: the entries' view-space positions. The projection's
    Jacobian (eta / z) [I | -p], p = (x, y) / z, stretches a length by at most
    (eta / z) sqrt(1 + |p|^2), so that times the longest axis bounds the footprint's sigma."""
    depth = np.maximum(-eye[:, 2], view.near)
    slope2 = (eye[:, 0] ** 2 + eye[:, 1] ** 2) / depth**2
    sigma_px = view.eta * splat_set.longest_sigma[order] * np.sqrt(1.0 + slope2) / depth
    reach = (KERNEL_CUTOFF_SIGMA * np.sqrt(sigma_px**2 + view.prefilter_variance)
             + FOOTPRINT_BOUND_MARGIN_PX)
    box = []
    for axis, size in enumerate((view.width, view.height)):
        centre = 0.5 * size + view.eta * (eye[:, axis] / depth + view.lens_shift[axis])
        box.append((np.minimum.reduceat(centre - reach, starts),
                    np.maximum.reduceat(centre + reach, starts)))
    return np.stack([box[0][0], box[1][0], box[0][1], box[1][1]], axis=1)


def typical_footprint_px(splat_set: SplatSet, order: np.ndarray, depth: np.ndarray,
                         view: View) -> float:
    """The median over the draw list of a splat's unblurred screen sigma (px): the geometric
    mean of its two longest axes projected at its depth, with the prefilter."""
    if len(order) == 0:
        return 0.0
    sigma_px = view.eta * splat_set.footprint_sigma[order] / depth
    return float(np.median(np.sqrt(sigma_px**2 + view.prefilter_variance)))


def alpha_slabs(splat_set: SplatSet, order: np.ndarray, view: View,
                cut_phase: float = 0.0) -> AlphaSlabs:
    """The depth slabs of a blurred alpha view's sorted draw list ``order`` (depth_order()).

    Why: CoC-widened splats with lowered peaks are veils, and veils of one surface composited
    "over" one another give a coverage 1 - exp(-sum alpha) and a colour weighted towards the
    first in the order, where the lens average shows the surface's pinhole image, blurred.
    Splats within ALPHA_SLAB_COCS CoC radii (scene units) in depth are therefore composited
    as one pinhole image, which is then blurred by each pixel's CoC disc (the GL pass and its
    twin, dofsplat.reference.alpha). The slab boundaries are where
    g(z) = the integral of dz / (ALPHA_SLAB_COCS a |1 - z/P|) (a the aperture radius, the CoC
    radius in scene units a |1 - z/P|) passes an integer: every slab is ALPHA_SLAB_COCS CoC radii
    deep at its depth, and the cut is a pure function of depth (no greedy scan); a slab also
    ends where the sorted depths jump by more than ALPHA_SLAB_GAP_COCS CoC radii (two surfaces
    apart in depth: the gathered pinhole image of one slab cannot show what its nearer surface
    hides of its farther one, composited "over" they can). Splats whose
    CoC radius is below ALPHA_SHARP_FOOTPRINTS typical footprints (typical_footprint_px();
    around the focus plane) form runs of sharp splats. ``cut_phase`` (in slabs, [0, 1)) moves
    every cut by that fraction of a slab: the renderer cuts at 0; tools/alpha_blur_variants.py
    measures how much the image depends on where the cuts fall (docs/captures.md).
    """
    eye = _eye_positions(splat_set, order, view)
    depth = -eye[:, 2]
    f = view.inverse_focus
    coc_px = view.coc_per_inverse_depth * np.abs(1.0 / depth - f)
    sharp = coc_px < ALPHA_SHARP_FOOTPRINTS * typical_footprint_px(splat_set, order, depth, view)
    aperture = view.coc_per_inverse_depth / view.eta
    near_side = depth * f < 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        if f > 0.0:
            # -ln(1 - z f) / f before the focus plane, ln(z f - 1) / f beyond it
            g = np.where(near_side, -np.log1p(-np.minimum(depth * f, 1.0)),
                         np.log(np.maximum(depth * f - 1.0, 0.0))) / f
        else:
            g = depth.copy()  # focused at infinity: the CoC is a in scene units everywhere
    g = np.where(sharp, 0.0, g / (ALPHA_SLAB_COCS * max(aperture, 1e-300)))
    # A new segment where the slab, the side of the focus plane or the sharpness changes
    # (consecutive sharp splats form one run) ...
    cell = np.floor(g + cut_phase)
    if len(order) == 0:
        return AlphaSlabs(np.zeros(0, np.int64), np.zeros(0, bool), np.zeros(0),
                          np.zeros((0, 4)))
    side = np.where(sharp, 2, near_side)  # a sharp run goes on across the focus plane
    # ... or where the sorted depths jump by more than ALPHA_SLAB_GAP_COCS CoC radii: a gap
    # between two surfaces, the nearer hiding part of the farther one from the lens centre.
    gap = np.diff(g) * ALPHA_SLAB_COCS > ALPHA_SLAB_GAP_COCS
    change = np.r_[True, (cell[1:] != cell[:-1]) | (side[1:] != side[:-1]) | (gap & ~sharp[1:])]
    starts = np.flatnonzero(change)
    coc_px_max = np.clip(np.maximum.reduceat(coc_px, starts), POSTFILTER_MIN_RADIUS_PX,
                         POSTFILTER_MAX_RADIUS_PX)
    return AlphaSlabs(starts.astype(np.int64), ~sharp[starts], coc_px_max,
                      segment_footprint_bounds_px(splat_set, order, eye, starts, view))


def guard_banded(view: View, guard_px: int) -> View:
    """The view with ``guard_px`` more pixels on each side at the same focal length (the
    principal point stays the image centre, so pixel (x, y) of the view is (x + g, y + g))."""
    return replace(view, width=view.width + 2 * guard_px, height=view.height + 2 * guard_px)
