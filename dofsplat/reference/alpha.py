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
(slab_gather; dofsplat.disc_gather), of colour Σ w C / Σ w A and opacity min(Σ w A,
ALPHA_MAX), composited "over" in the slab's place, except at a seam: right behind the previous
slab's entry (coverage p) at the pixel, the share of it beside that slab in the pinhole view
(each pinhole pixel's coverage times the previous slab's pinhole transmittance there) is added
to p and the rest composited "over" it, in all at most ALPHA_MAX (alpha_slab_resolve.frag).
"""

import numpy as np

from dofsplat.constants import ALPHA_MAX, POSTFILTER_MAX_RADIUS_PX, POSTFILTER_MIN_RADIUS_PX
from dofsplat.disc_gather import disc_cover, lattice_area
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


def slab_gather(color: np.ndarray, depth: np.ndarray, previous_coverage: np.ndarray | None,
                view: View, guard_px: int, reach_px: float) -> tuple[np.ndarray, np.ndarray]:
    """A slab's pinhole image spread by its CoC discs (twin of alpha_slab_gather.frag): at each
    pixel i of ``view``, the sum over the banded pixels j within ``reach_px`` (the slab's
    largest CoC radius) of w = disc_cover(|i - j|, R_j) / lattice_area(R_j), R_j the CoC radius
    of j's mean depth Σ T α z / A, times (C_j, A_j) and (A_j z_j, A_j t_j), t_j the previous
    slab's pinhole transmittance at j (1 without ``previous_coverage``). ``color``, ``depth``
    and ``previous_coverage`` are slab_pinhole_image()'s flat banded images. Returns flat (n, 4)
    (Σ w C, Σ w A) and (n, 2) (Σ w A z, Σ w A t), n the view's pixels (GL orientation)."""
    banded_w, banded_h = view.width + 2 * guard_px, view.height + 2 * guard_px
    coverage = color[:, 3]
    covered = coverage > 0.0
    inverse_depth = np.zeros_like(coverage)
    inverse_depth[covered] = coverage[covered] / depth[covered]
    radius = np.clip(view.coc_per_inverse_depth * np.abs(inverse_depth - view.inverse_focus),
                     POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX)
    beside = np.ones_like(coverage) if previous_coverage is None else 1.0 - previous_coverage
    fields = np.concatenate([color, (depth * covered)[:, None], (coverage * beside)[:, None]], 1)
    fields = (fields / lattice_area(radius)[:, None]).reshape(banded_h, banded_w, 6)
    radius = radius.reshape(banded_h, banded_w)
    sums = np.zeros((view.height, view.width, 6))
    k = int(np.ceil(reach_px + 0.5)) - 1
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            cover = disc_cover(np.hypot(dx, dy), radius)
            if not cover.any():
                continue
            rows = slice(guard_px + dy, guard_px + dy + view.height)
            cols = slice(guard_px + dx, guard_px + dx + view.width)
            sums += (cover[..., None] * fields)[rows, cols]
    sums = sums.reshape(-1, 6)
    return sums[:, :4], sums[:, 4:]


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
        sums, depth_sums = slab_gather(color, depth, previous, view, guard,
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
