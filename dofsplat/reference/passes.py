"""NumPy twins of the per-layer GL passes and the resolve.

Per-pixel buffers here are in GL window orientation (row 0 is the bottom row), exactly as the GPU
textures read back; only the final image is flipped to rows top-to-bottom (DESIGN §1).
"""

from dataclasses import dataclass

import numpy as np

from dofsplat.constants import (
    EMPTY_COVERAGE,
    EMPTY_DEPTH,
    KERNEL_CUTOFF_SIGMA,
    LARGEST_BOUND,
    LAYER_BOUND_SIGMA,
    LAYER_LINK_COVERAGE,
    LAYER_MERGE_FADE,
    LAYER_MERGE_RANGES,
    MERGE_FADE_RANGE_RATIO_FROM,
    MERGE_FADE_RANGE_RATIO_FULL,
    OPAQUE_COVERAGE,
    SIGMA_PER_RADIUS,
)
from dofsplat.disc_profile import disc_profile
from dofsplat.screen_splats import ScreenSplats
from dofsplat.view import View


@dataclass
class Fragments:
    """Every fragment inside a splat's cutoff (twin of splat_quad.vert + kernel_profile())."""

    pixel: np.ndarray  # (F,) flat index y * W + x
    splat: np.ndarray  # (F,) splat index
    weight: np.ndarray  # (F,) rho
    inside_disc: np.ndarray  # (F,) bool: within the splat's disc on screen (r^2 <= radius^2)
    bounds_layer: np.ndarray  # (F,) bool: within LAYER_BOUND_SIGMA beyond the CoC disc
    view_depth: np.ndarray  # (F,) fragment_depth_interval()'s depth ...
    depth_range: np.ndarray  # (F,) ... and range
    merge_range: np.ndarray  # (F,)


def rasterize(screen: ScreenSplats, view: View) -> Fragments:
    """Fragments of the visible splats' bounding quads whose pixel centre lies in the cutoff."""
    w, h = view.width, view.height
    idx = np.flatnonzero(screen.visible)
    c, e = screen.center_px[idx], screen.half_extent_px[idx]
    lo = np.clip(np.ceil(c - e - 0.5), 0, [w, h]).astype(np.int64)
    hi = np.clip(np.floor(c + e - 0.5) + 1, 0, [w, h]).astype(np.int64)
    size = np.maximum(hi - lo, 0)
    count = size[:, 0] * size[:, 1]
    splat = np.repeat(idx, count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    width = np.repeat(size[:, 0], count)
    x = np.repeat(lo[:, 0], count) + local % np.maximum(width, 1)
    y = np.repeat(lo[:, 1], count) + local // np.maximum(width, 1)
    frag_px = np.stack([x + 0.5, y + 0.5], axis=1)

    d = frag_px - screen.center_px[splat]
    a, b, cc = screen.conic[splat].T
    r2 = d[:, 0] ** 2 * a + 2 * d[:, 0] * d[:, 1] * b + d[:, 1] ** 2 * cc
    disc = screen.disc_radius_sigmas[splat]
    keep = r2 <= (disc + KERNEL_CUTOFF_SIGMA) ** 2
    splat, frag_px, r2, disc = splat[keep], frag_px[keep], r2[keep], disc[keep]
    shear = 1.0 + np.sum((frag_px - screen.center_px[splat]) * screen.coc_weight_slope[splat], 1)
    weight = screen.amplitude[splat] * disc_profile(r2, disc) * np.maximum(shear, 0.0)
    depth, depth_range = fragment_depth_interval(screen, splat, frag_px, view)
    return Fragments(
        pixel=(y[keep] * w + x[keep]),
        splat=splat,
        weight=weight,
        inside_disc=r2 <= (disc + 1.0 / SIGMA_PER_RADIUS) ** 2,
        bounds_layer=r2 <= (disc + LAYER_BOUND_SIGMA) ** 2,
        view_depth=depth,
        depth_range=depth_range,
        merge_range=screen.merge_range[splat],
    )


def fragment_depth_interval(screen: ScreenSplats, splat: np.ndarray, frag_px: np.ndarray,
                            view: View) -> tuple[np.ndarray, np.ndarray]:
    """Each fragment's depth and same-surface range (splat_fragment.glsl's
    fragment_depth_interval()): the tangent plane's depth with the splat's range inside its
    disc; outside it the interval from the rim point's depth to the plane's (at most
    fringe_depth_range away), widened by that range; the centre depth with the widest range
    where the ray misses the plane."""
    viewport = np.array([view.width, view.height], np.float64)
    ray = np.concatenate(
        [(frag_px - 0.5 * viewport) / view.eta - view.lens_shift, -np.ones((len(splat), 1))],
        axis=1,
    )
    p, u, v = screen.eye_position[splat], screen.eye_axis_u[splat], screen.eye_axis_v[splat]
    tangent_range = screen.depth_range[splat]
    fringe_range = screen.fringe_depth_range[splat]
    normal = np.cross(u, v)
    denom = np.sum(normal * ray, axis=1)
    degenerate = np.abs(denom) < 1e-12 * np.sum(normal * normal, axis=1)
    t = np.sum(normal * p, axis=1) / np.where(degenerate, 1.0, denom)
    missed = degenerate | (t <= 0)
    q = t[:, None] * ray - p
    uu = np.sum(q * u, axis=1) / np.maximum(np.sum(u * u, axis=1), 1e-300)
    vv = np.sum(q * v, axis=1) / np.maximum(np.sum(v * v, axis=1), 1e-300)
    r = np.hypot(uu, vv)
    rim = 1.0 / SIGMA_PER_RADIUS
    inside = r <= rim
    scale = rim / np.where(inside, 1.0, r)
    rim_depth = -(p[:, 2] + scale * (uu * u[:, 2] + vv * v[:, 2]))
    span = np.where(inside, 0.0, np.clip(t - rim_depth, -fringe_range, fringe_range))
    depth = np.where(missed, screen.view_depth[splat],
                     np.where(inside, t, rim_depth + 0.5 * span))
    extra = np.where(missed, fringe_range, 0.5 * np.abs(span))
    return depth, tangent_range + extra


def _near_far_ends(frags: Fragments, view: View) -> tuple[np.ndarray, np.ndarray]:
    near = np.clip((frags.view_depth - frags.depth_range) / view.depth_scale, 0, 1)
    far = np.clip((frags.view_depth + frags.depth_range) / view.depth_scale, 0, LARGEST_BOUND)
    return near, far


def _not_taken(frags: Fragments, near: np.ndarray, previous_layer_depth: np.ndarray | None):
    if previous_layer_depth is None:
        return np.ones(len(near), bool)
    return near > previous_layer_depth.ravel()[frags.pixel]


def visibility_pass(frags: Fragments, view: View, previous_layer_depth: np.ndarray | None,
                    bound_by_discs_only: bool = False) -> np.ndarray:
    """The layer's bound per pixel: the nearest far end of the fragments not yet taken that
    bound a layer (only those inside their splat's disc with ``bound_by_discs_only``), as view
    depth / depth_scale (EMPTY_DEPTH where there is none). (H, W)."""
    near, far = _near_far_ends(frags, view)
    keep = _not_taken(frags, near, previous_layer_depth)
    keep &= frags.inside_disc if bound_by_discs_only else frags.bounds_layer
    depth = np.full(view.width * view.height, EMPTY_DEPTH)
    np.minimum.at(depth, frags.pixel[keep], far[keep])
    return depth.reshape(view.height, view.width)


def accumulation_pass(frags: Fragments, screen: ScreenSplats, view: View,
                      previous_layer_depth: np.ndarray | None,
                      layer_depth: np.ndarray,
                      bounding_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Sums of (rho c, rho) and (rho depth, rho opacity, rho merge range, rho) over the fragments of
    this layer: not taken by an earlier layer, near end at or in front of the layer's bound
    (``bounding_only``: of those, the ones that bound a layer, accumulate.frag's
    BOUNDING_FRAGMENTS_ONLY).

    Exact (float64) whatever ``render.accumulation_precision`` says: GL leaves the rounding of
    a float16 blend result to the implementation (llvmpipe truncates), so the reference holds
    both precisions to the sums they approximate (tests/test_extremes.py bounds the difference).
    """
    near, _ = _near_far_ends(frags, view)
    keep = _not_taken(frags, near, previous_layer_depth)
    keep &= near <= layer_depth.ravel()[frags.pixel]
    if bounding_only:
        keep &= frags.bounds_layer
    px, rho, s = frags.pixel[keep], frags.weight[keep], frags.splat[keep]
    n = view.width * view.height
    color_weight = np.zeros((n, 4))
    depth_opacity_range = np.zeros((n, 4))
    for channel, values in enumerate([*(rho[:, None] * screen.color[s]).T, rho]):
        color_weight[:, channel] = np.bincount(px, values, minlength=n)
    for channel, values in enumerate(
        [rho * frags.view_depth[keep], rho * screen.opacity[s], rho * frags.merge_range[keep], rho]
    ):
        depth_opacity_range[:, channel] = np.bincount(px, values, minlength=n)
    shape = (view.height, view.width, 4)
    return color_weight.reshape(shape), depth_opacity_range.reshape(shape)


def free_share(limits: np.ndarray, merge_range: np.ndarray,
               link_merge_range: np.ndarray) -> np.ndarray:
    """Of the free area, how much a layer whose gap to its link is ``limits`` (> 1) times the
    same-surface limit takes as a joining layer would, as resolve.frag's free_share(): where
    its mean merge range is MERGE_FADE_RANGE_RATIO_FROM .. _FULL times the link's, the switch to
    "over" fades out over LAYER_MERGE_FADE limits."""
    range_ratio = np.where(link_merge_range > 0,
                           merge_range / np.where(link_merge_range > 0, link_merge_range, 1.0),
                           MERGE_FADE_RANGE_RATIO_FULL)
    return ((1.0 - _smoothstep(1.0, 1.0 + LAYER_MERGE_FADE, limits))
            * _smoothstep(MERGE_FADE_RANGE_RATIO_FROM, MERGE_FADE_RANGE_RATIO_FULL, range_ratio))


def _smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    """GLSL's smoothstep."""
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def resolve_pass(color_weights: list[np.ndarray], depth_opacity_ranges: list[np.ndarray],
                 view: View, background: np.ndarray, single_layer_resolve: bool) -> np.ndarray:
    """Normalise, group the layers of one surface (a layer joins the open group when its mean
    depth is within LAYER_MERGE_RANGES of its and the group's link layer's summed merge ranges;
    a joining layer becomes the link where its coverage is LAYER_LINK_COVERAGE of the link's or
    more), composite the groups front to back over the background. Inside a group the layers'
    coverages are disjoint areas of the pixel, taken front to back (a layer adds min(coverage,
    the area its group leaves free)); a group composites with alpha = area * area-weighted
    opacity. Colour and coverage come from ``color_weights``; presence, grouping and the mean
    depth, range and opacity from ``depth_opacity_ranges`` alone (their own sum rho in channel
    3), as in resolve.frag. A layer's pixel below EMPTY_COVERAGE decides no grouping: it joins
    the open group, or is composited alone where none is open. Returns (H, W, 4) RGBA in GL
    orientation; A is the total coverage 1 - transmittance. A layer that fails the test by
    little, much more blurred than its link, starts its group with a share of the free area
    (``free_share``), as resolve.frag."""
    shape = (view.height, view.width)
    composited = np.zeros((*shape, 3))
    transmittance = np.ones(shape)
    group_light = np.zeros((*shape, 3))
    group_area = np.zeros(shape)
    group_opacity = np.zeros(shape)
    link_dor = np.zeros((*shape, 4))  # the open group's link layer; w = 0: no group open
    group_free_share = np.zeros(shape)  # of the free area, the open group's alpha (free_share)

    def add_to_group(mask: np.ndarray, cw: np.ndarray, dor: np.ndarray) -> None:
        weight = cw[..., 3]
        coverage = weight / OPAQUE_COVERAGE if single_layer_resolve else weight
        area = np.where(mask, np.clip(coverage, 0.0, 1.0 - group_area), 0.0)
        color = cw[..., :3] / np.where(weight > 0, weight, 1.0)[..., None]
        opacity = dor[..., 1] / np.where(mask, dor[..., 3], 1.0)
        group_light[...] += area[..., None] * color
        group_opacity[...] += area * opacity
        group_area[...] += area

    def composite_group(mask: np.ndarray) -> None:
        nonlocal composited, transmittance
        lit = mask & (group_area > 0)
        alpha = group_opacity  # its area times its area-weighted opacity
        free_alpha = np.minimum(alpha / np.where(transmittance > 0, transmittance, 1.0), 1.0)
        free_alpha = np.where(transmittance > 0, free_alpha, 1.0)
        alpha = alpha + group_free_share * (free_alpha - alpha)
        per_light = transmittance * alpha / np.where(lit, group_area, 1.0)
        composited = composited + np.where(lit, per_light, 0.0)[..., None] * group_light
        transmittance = np.where(lit, transmittance * (1 - alpha), transmittance)
        for buffer in (group_light, group_area, group_opacity, link_dor, group_free_share):
            buffer[mask] = 0

    for cw, dor in zip(color_weights, depth_opacity_ranges, strict=True):
        open_group = link_dor[..., 3] > 0
        faint = (dor[..., 3] > 0) & (dor[..., 3] < EMPTY_COVERAGE)
        present = dor[..., 3] >= EMPTY_COVERAGE
        w = np.where(present, dor[..., 3], 1.0)
        lw = np.where(open_group, link_dor[..., 3], 1.0)
        gap = dor[..., 0] / w - link_dor[..., 0] / lw
        limit = LAYER_MERGE_RANGES * (dor[..., 2] / w + link_dor[..., 2] / lw)
        same = open_group & (gap <= limit)
        starts = present & open_group & ~same
        # the gap in limits: past the fade where the limit is 0
        limits = np.where(limit > 0, gap / np.where(limit > 0, limit, 1.0), 1.0 + LAYER_MERGE_FADE)
        share = free_share(limits, dor[..., 2] / w, link_dor[..., 2] / lw)
        composite_group(starts)
        group_free_share[starts] = share[starts]
        add_to_group(present | faint, cw, dor)
        link = present & (~same | (dor[..., 3] >= LAYER_LINK_COVERAGE * link_dor[..., 3]))
        link_dor[link] = dor[link]
        composite_group(faint & ~open_group)
    composite_group(link_dor[..., 3] > 0)
    rgb = composited + transmittance[..., None] * np.asarray(background, np.float64)
    return np.concatenate([rgb, (1 - transmittance)[..., None]], axis=2)
