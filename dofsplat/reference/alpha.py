"""NumPy twin of the alpha-compositing pass (``[render] compositing = "alpha"``, the captures'
own model; shaders/alpha_composite.frag and alpha_slab_*.frag, ``dofsplat.gl.alpha.AlphaPass``).

Every fragment is composited "over" in the order of its splat, which is the draw order
(``dofsplat.pipeline.depth_order``: nearest centre view depth first), with
α = min(opacity · kernel, ALPHA_MAX): the kernel is the splat's screen kernel with peak 1 when it
is not blurred (3DGS's exp(-dᵀ Σ'⁻¹ d / 2)), and under CoC blur the same kernel widened with its
peak lowered so that its integral is kept (the setup stage's alpha amplitude). The GPU draws the
splats in that order with front-to-back "under" blending of premultiplied colour, which gives
the same sums up to float32.

A blurred view composites by the segments of ``dofsplat.pipeline.alpha_slabs``: sharp splats
one by one as above; a depth slab as one entry per pixel: its own pinhole image (its splats
unblurred, composited "over" in order, over a guard band around the viewport:
slab_pinhole_image) spread by each pixel's soft CoC disc of its mean depth, energy kept
(slab_blur, on a pyramid: dofsplat.disc_gather), of colour Σ w C / Σ w A and opacity min(Σ w A,
ALPHA_MAX), composited "over" in the slab's place, except at a seam: right behind the previous
slab's entry (coverage p) at the pixel, the share of it beside that slab in the pinhole view
(each pinhole pixel's coverage times the previous slab's pinhole transmittance there) is added
to p and the rest composited "over" it, in all at most ALPHA_MAX (alpha_slab_resolve.frag).
"""

import numpy as np

from dofsplat.constants import (
    ALPHA_MAX,
    ALPHA_SLAB_LEVEL_RADIUS_PX,
    POSTFILTER_MAX_RADIUS_PX,
    POSTFILTER_MIN_RADIUS_PX,
)
from dofsplat.disc_gather import disc_cover, lattice_area, level_up_share, slab_top_level
from dofsplat.pipeline import AlphaSlabs, guard_banded, pinhole_of
from dofsplat.reference.passes import Fragments
from dofsplat.screen_splats import ScreenSplats
from dofsplat.view import View


def _fragment_alpha(frags: Fragments, screen: ScreenSplats) -> np.ndarray:
    return np.minimum(frags.weight * screen.opacity[frags.splat], ALPHA_MAX)


def _over_weights(pixel: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of entries ordered per pixel (front first): each one's T α (T the product of 1 - α of
    the entries before it at its pixel, a running sum of logs restarted at each pixel;
    α <= ALPHA_MAX < 1) and its log(1 - α)."""
    log_keep = np.log1p(-alpha)
    running = np.cumsum(log_keep)
    first = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]][: len(pixel)])
    start = np.repeat(running[first] - log_keep[first], np.diff(np.r_[first, len(pixel)]))
    return np.exp(running - log_keep - start) * alpha, log_keep


def slab_pinhole_image(pinhole: Fragments, screen: ScreenSplats, first: int, count: int,
                       banded: View) -> tuple[np.ndarray, np.ndarray]:
    """One slab's own pinhole image (twin of alpha_composite.frag drawing the slab's splats
    unblurred into its scratch targets): the fragments of the ``count`` splats from row
    ``first`` in the guard-banded pinhole view ``banded``, composited "over" in order.
    Returns flat (n, 4) (Σ T α c, A) and (n,) Σ T α z, n the banded view's pixels."""
    n = banded.width * banded.height
    keep = (pinhole.splat >= first) & (pinhole.splat < first + count)
    sequence = np.flatnonzero(keep)[np.argsort(pinhole.pixel[keep], kind="stable")]
    pixel, splat = pinhole.pixel[sequence], pinhole.splat[sequence]
    weight, log_keep = _over_weights(pixel, _fragment_alpha(pinhole, screen)[sequence])
    color = np.zeros((n, 4))
    for c in range(3):
        color[:, c] = np.bincount(pixel, weight * screen.color[splat, c], minlength=n)
    color[:, 3] = -np.expm1(np.bincount(pixel, log_keep, minlength=n))
    depth = np.bincount(pixel, weight * screen.view_depth[splat], minlength=n).astype(np.float64)
    return color, depth


def slab_sources(color: np.ndarray, depth: np.ndarray, previous_coverage: np.ndarray | None,
                 banded: View) -> np.ndarray:
    """Level 0 of a slab's pyramid (twin of alpha_slab_sources.frag): per banded pixel
    (C, A, A z, A t), z its mean depth Σ T α z / A and t the previous slab's pinhole
    transmittance there (1 without ``previous_coverage``), from slab_pinhole_image()'s flat
    images. Returns (h, w, 6)."""
    coverage = color[:, 3]
    beside = np.ones_like(coverage) if previous_coverage is None else 1.0 - previous_coverage
    fields = np.concatenate([color, depth[:, None], (coverage * beside)[:, None]], axis=1)
    return fields.reshape(banded.height, banded.width, 6)


def _radius_px(sums: np.ndarray, view: View) -> np.ndarray:
    """CoC radius (px) of each texel's mean depth Σ A z / Σ A (twin of slab_radius_px() in
    disc_gather.glsl); POSTFILTER_MIN_RADIUS_PX where nothing covers it."""
    coverage, weighted_depth = sums[..., 3], sums[..., 4]
    covered = (coverage > 0.0) & (weighted_depth != 0.0)
    inverse_depth = np.zeros_like(coverage)
    inverse_depth[covered] = coverage[covered] / weighted_depth[covered]
    radius = view.coc_per_inverse_depth * np.abs(inverse_depth - view.inverse_focus)
    return np.where(covered, np.clip(radius, POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX),
                    POSTFILTER_MIN_RADIUS_PX)


def slab_downsample(sums: np.ndarray, view: View, level: int, top_level: int) -> np.ndarray:
    """The next level of a slab's pyramid (twin of alpha_slab_downsample.frag): each texel the
    sum of the four below it, each of those taken by its level_up_share(). Returns
    (ceil(h / 2), ceil(w / 2), 6)."""
    up = sums * level_up_share(_radius_px(sums, view), level, top_level)[..., None]
    h, w = sums.shape[:2]
    up = np.pad(up, ((0, h % 2), (0, w % 2), (0, 0)))
    return up.reshape(up.shape[0] // 2, 2, up.shape[1] // 2, 2, 6).sum(axis=(1, 3))


def slab_prepare(sums: np.ndarray, view: View, level: int,
                 top_level: int) -> tuple[np.ndarray, np.ndarray]:
    """What a level spreads (twin of alpha_slab_prepare.frag): each texel's sums less its
    share moved up, over the lattice area of its disc, and that disc's radius in texels
    (its CoC radius over 2^level, at least POSTFILTER_MIN_RADIUS_PX; 0 where it spreads
    nothing). Returns (h, w, 6) fields and (h, w) radii."""
    radius_px = _radius_px(sums, view)
    radius = np.maximum(radius_px / 2.0 ** level, POSTFILTER_MIN_RADIUS_PX)
    kept = 1.0 - level_up_share(radius_px, level, top_level)
    fields = sums * (kept / lattice_area(radius))[..., None]
    return fields, np.where(fields[..., 3] > 0.0, radius, 0.0)


def slab_gather(fields: np.ndarray, radius: np.ndarray, origin: int, shape: tuple[int, int],
                reach: float) -> np.ndarray:
    """One level spread by its discs (twin of alpha_slab_gather.frag): at each receiving
    texel (``shape`` = (h, w) of them, texel (x, y) of the receivers being (x + origin,
    y + origin) of the level), the sum over the texels j within ``reach`` texels of
    disc_cover(|i - j|, r_j) times j's prepared fields (slab_prepare()). Returns (h, w, 6)."""
    k = int(np.ceil(reach + 0.5)) - 1
    padded = np.pad(fields, ((k, k), (k, k), (0, 0)))
    radius = np.pad(radius, k)
    sums = np.zeros((*shape, 6))
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            cover = disc_cover(np.hypot(dx, dy), radius)
            if not cover.any():
                continue
            rows = slice(k + origin + dy, k + origin + dy + shape[0])
            cols = slice(k + origin + dx, k + origin + dx + shape[1])
            sums += (cover[..., None] * padded)[rows, cols]
    return sums


def slab_upsample(level_sums: np.ndarray, level: int, guard_px: int, view: View) -> np.ndarray:
    """A coarse level's gathered sums at the view's pixels (twin of alpha_slab_upsample.frag):
    interpolated bilinearly between texel centres (clamped at the level's edge) and divided
    by the 4^level pixels a texel holds. Returns (H, W, 6)."""
    scale = 2.0 ** level
    h, w = level_sums.shape[:2]

    def taps(count: int, size: int):
        at = np.clip((np.arange(count) + guard_px + 0.5) / scale - 0.5, 0.0, size - 1.0)
        low = np.minimum(np.floor(at).astype(np.int64), max(size - 2, 0))
        return low, np.minimum(low + 1, size - 1), at - low

    x0, x1, fx = taps(view.width, w)
    y0, y1, fy = taps(view.height, h)
    fx, fy = fx[None, :, None], fy[:, None, None]
    rows0, rows1 = level_sums[y0], level_sums[y1]
    return (((rows0[:, x0] * (1.0 - fx) + rows0[:, x1] * fx) * (1.0 - fy)
             + (rows1[:, x0] * (1.0 - fx) + rows1[:, x1] * fx) * fy) / (scale * scale))


def slab_blur(color: np.ndarray, depth: np.ndarray, previous_coverage: np.ndarray | None,
              view: View, guard_px: int, reach_px: float) -> tuple[np.ndarray, np.ndarray]:
    """A slab's pinhole image spread by its CoC discs, each pixel j over the pixels i with
    w = disc_cover(|i - j|, R_j) / lattice_area(R_j), R_j the CoC radius of j's mean depth,
    on the pyramid of dofsplat.disc_gather (AlphaPass's passes for one slab, in order):
    sources, then per level its prepared fields gathered (level 0 at the view's pixels, each
    coarser one at its texels, interpolated to the pixels) and the next level. ``color``,
    ``depth`` and ``previous_coverage`` are slab_pinhole_image()'s flat banded images,
    ``reach_px`` the slab's largest CoC radius. Returns flat (n, 4) (Σ w C, Σ w A) and (n, 2)
    (Σ w A z, Σ w A t), n the view's pixels (GL orientation)."""
    banded = guard_banded(pinhole_of(view), guard_px)
    top = slab_top_level(reach_px)
    sums = slab_sources(color, depth, previous_coverage, banded)
    total = np.zeros((view.height, view.width, 6))
    for level in range(top + 1):
        fields, radius = slab_prepare(sums, view, level, top)
        reach = min(2.0 * ALPHA_SLAB_LEVEL_RADIUS_PX, reach_px / 2.0 ** level)
        if level == 0:
            total += slab_gather(fields, radius, guard_px, (view.height, view.width), reach)
        else:
            gathered = slab_gather(fields, radius, 0, sums.shape[:2], reach)
            total += slab_upsample(gathered, level, guard_px, view)
        if level < top:
            sums = slab_downsample(sums, view, level, top)
    total = total.reshape(-1, 6)
    return total[:, :4], total[:, 4:]


def alpha_composite_pass(frags: Fragments, screen: ScreenSplats, view: View,
                         background: np.ndarray, slabs: AlphaSlabs | None = None,
                         pinhole: Fragments | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The fragments of the splats composited front to back in their row order (the draw
    order) over ``background``; with ``slabs`` (a blurred view; ``pinhole``: the fragments of
    the same rows set up without CoC in the view guard-banded by ``slabs.guard_px``), a depth
    slab as one entry per pixel. Returns, in GL orientation, the image (H, W, 4): RGB and
    A = 1 - transmittance, and the depth target (H, W, 4): (Σ T α z, 0, 0, A), z the splat's
    centre view depth (what the postfilter reads)."""
    alpha = _fragment_alpha(frags, screen)
    if slabs is None:
        segment = np.zeros(len(screen.opacity), np.int64)
        keep = np.ones(len(frags.pixel), bool)
    else:
        segment = np.searchsorted(slabs.starts, np.arange(len(screen.opacity)), "right") - 1
        keep = slabs.slab_of(len(screen.opacity))[frags.splat] < 0  # sharp splats' fragments
    rows = frags.splat[keep]
    entries = {"pixel": [frags.pixel[keep]], "segment": [segment[rows]], "row": [rows],
               "alpha": [alpha[keep]], "color": [screen.color[rows]],
               "depth": [screen.view_depth[rows]], "beside": [np.ones(len(rows))],
               "slab": [np.full(len(rows), -1)]}
    if slabs is not None:
        _slab_entries(entries, pinhole, screen, slabs, view)
    columns = {key: np.concatenate(parts) for key, parts in entries.items()}
    # Per pixel, front to back: by segment, and within a sharp run by the draw order.
    sequence = np.lexsort((columns["row"], columns["segment"], columns["pixel"]))
    pixel, slab, alpha, beside, color, depth = (
        columns[key][sequence] for key in ("pixel", "slab", "alpha", "beside", "color", "depth"))
    alpha = _seam_alpha(pixel, slab, alpha, beside)
    weight, log_keep = _over_weights(pixel, alpha)
    n = view.width * view.height
    # (float64 sums even with no fragment at all, where bincount gives integers)
    rgb = np.stack([np.bincount(pixel, weight * color[:, c], minlength=n) for c in range(3)],
                   axis=1).astype(np.float64)
    coverage = 1.0 - np.exp(np.bincount(pixel, log_keep, minlength=n))
    rgb += (1.0 - coverage)[:, None] * np.asarray(background, np.float64)
    image = np.concatenate([rgb, coverage[:, None]], axis=1)
    depth_target = np.zeros((n, 4))
    depth_target[:, 0] = np.bincount(pixel, weight * depth, minlength=n)
    depth_target[:, 3] = coverage
    shape = (view.height, view.width, 4)
    return image.reshape(shape), depth_target.reshape(shape)


def _slab_entries(entries: dict[str, list[np.ndarray]], pinhole: Fragments,
                  screen: ScreenSplats, slabs: AlphaSlabs, view: View) -> None:
    """Append each slab's entries (one per pixel its gather reaches; the resolve pass discards
    a pixel whose slab sums to 0) to ``entries``: opacity min(Σ w A, ALPHA_MAX), colour
    Σ w C / Σ w A, depth Σ w A z / Σ w A and the share beside the previous slab
    Σ w A t / Σ w A (twin of alpha_slab_resolve.frag's inputs)."""
    guard = slabs.guard_px
    banded = guard_banded(pinhole_of(view), guard)
    previous = None  # the previous segment's pinhole coverage where it is a slab
    for index, (first, count, summed) in enumerate(slabs.segments(len(screen.opacity))):
        if not summed:
            previous = None
            continue
        color, depth = slab_pinhole_image(pinhole, screen, first, count, banded)
        sums, depth_sums = slab_blur(color, depth, previous, view, guard,
                                     float(slabs.coc_px_max[index]))
        total = sums[:, 3]
        pixels = np.flatnonzero(total > 0.0)
        total = total[pixels]
        entries["pixel"].append(pixels)
        entries["segment"].append(np.full(len(pixels), index))
        entries["row"].append(np.full(len(pixels), first))
        entries["alpha"].append(np.minimum(total, ALPHA_MAX))
        entries["color"].append(sums[pixels, :3] / total[:, None])
        entries["depth"].append(depth_sums[pixels, 0] / total)
        entries["beside"].append(np.clip(depth_sums[pixels, 1] / total, 0.0, 1.0))
        entries["slab"].append(np.full(len(pixels), index))
        previous = color[:, 3]


def _seam_alpha(pixel: np.ndarray, slab: np.ndarray, coverage: np.ndarray,
                beside_share: np.ndarray) -> np.ndarray:
    """The alpha each entry is composited "over" with: its coverage a, except for a slab's
    entry right behind the previous slab's (coverage p) at its pixel, a seam: the share of a
    beside that slab is added to p, the rest composited "over" it, in all at most ALPHA_MAX
    (alpha_slab_resolve.frag)."""
    seam = np.r_[False, (pixel[1:] == pixel[:-1]) & (slab[:-1] >= 0)
                 & (slab[1:] == slab[:-1] + 1)]
    p = np.r_[0.0, coverage[:-1]]
    beside = coverage * beside_share
    merged = (np.maximum(np.minimum(beside + (1.0 - p) * (coverage - beside), ALPHA_MAX - p), 0.0)
              / (1.0 - p))
    return np.where(seam, merged, coverage)
