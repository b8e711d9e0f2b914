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
one by one as above; the splats of a depth slab summed per pixel, each fragment weighted
w = α·γ (γ: the slab's own pinhole coverage per unit α at the splat's centre pixel), into one
entry of colour Σ w c / Σ w and opacity a = min(Σ w, ALPHA_MAX), composited "over" in the
slab's place, except at a seam: right behind the previous slab's entry (coverage p) at the
pixel, the share of it beside that slab in the pinhole view (each splat's weight times t, the
previous slab's pinhole transmittance at its centre) is added to p and the rest composited
"over" it, in all at most ALPHA_MAX (alpha_slab_resolve.frag).
"""

import numpy as np

from dofsplat.constants import ALPHA_MAX
from dofsplat.pipeline import AlphaSlabs
from dofsplat.reference.passes import Fragments
from dofsplat.screen_splats import ScreenSplats
from dofsplat.view import View


def _fragment_alpha(frags: Fragments, screen: ScreenSplats) -> np.ndarray:
    return np.minimum(frags.weight * screen.opacity[frags.splat], ALPHA_MAX)


def slab_coverage_weights(pinhole: Fragments, screen: ScreenSplats, slabs: AlphaSlabs,
                          view: View) -> tuple[np.ndarray, np.ndarray]:
    """Per splat of a slab, γ = (1 - Π(1 - α)) / Σ α of its slab's pinhole fragments at the
    splat's centre pixel (clamped to the viewport; 1 where the sum is 0), and 1 for splats of
    sharp runs; and t, the transmittance Π(1 - α) of the previous slab's pinhole fragments at
    that pixel where the segment before the splat's is a slab (1 otherwise): twin of
    alpha_slab_coverage.frag and the lookups in alpha_slab_sums.frag."""
    n = view.width * view.height
    slab = slabs.slab_of(len(screen.opacity))
    alpha = _fragment_alpha(pinhole, screen)
    in_slab = slab[pinhole.splat] >= 0
    key = slab[pinhole.splat][in_slab] * n + pinhole.pixel[in_slab]
    keys, inverse = np.unique(key, return_inverse=True)
    sums = np.bincount(inverse, alpha[in_slab], minlength=len(keys))
    log_keep = np.bincount(inverse, np.log1p(-alpha[in_slab]), minlength=len(keys))
    gamma, beside = np.ones(len(slab)), np.ones(len(slab))
    if len(keys) == 0:
        return gamma, beside
    centre = np.floor(screen.center_px).astype(np.int64)
    x = np.clip(centre[:, 0], 0, view.width - 1)
    y = np.clip(centre[:, 1], 0, view.height - 1)

    def lookup(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wanted = ids * n + y * view.width + x
        at = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
        return at, (ids >= 0) & (keys[at] == wanted)

    at, hit = lookup(slab)
    hit &= sums[at] > 0.0
    gamma[hit] = -np.expm1(log_keep[at[hit]]) / sums[at[hit]]
    previous = np.where(slab >= 1, slab - 1, -1)
    previous[previous >= 0] = np.where(slabs.summed[previous[previous >= 0]],
                                       previous[previous >= 0], -1)
    at, hit = lookup(previous)
    beside[hit] = np.exp(log_keep[at[hit]])
    return gamma, beside


def alpha_composite_pass(frags: Fragments, screen: ScreenSplats, view: View,
                         background: np.ndarray, slabs: AlphaSlabs | None = None,
                         pinhole: Fragments | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The fragments of the splats composited front to back in their row order (the draw
    order) over ``background``; with ``slabs`` (a blurred view; ``pinhole``: the fragments of
    the same rows set up without CoC), a depth slab's fragments as one entry per pixel.
    Returns, in GL orientation, the image (H, W, 4): RGB and A = 1 - transmittance, and the
    depth target (H, W, 4): (Σ T α z, 0, 0, A), z the splat's centre view depth (what the
    postfilter reads)."""
    alpha = _fragment_alpha(frags, screen)
    color = screen.color[frags.splat]
    depth = screen.view_depth[frags.splat]
    # Per pixel, front to back; rasterize() lists fragments splat by splat, so a stable sort
    # by pixel keeps the draw order within each pixel.
    sequence = np.argsort(frags.pixel, kind="stable")
    pixel, alpha = frags.pixel[sequence], alpha[sequence]
    color, depth = color[sequence], depth[sequence]
    if slabs is not None:
        slab = slabs.slab_of(len(screen.opacity))
        gamma, beside = slab_coverage_weights(pinhole, screen, slabs, view)
        row = frags.splat[sequence]
        pixel, entry_slab, alpha, beside_share, color, depth = _sum_slabs(
            pixel, slab[row], alpha * gamma[row], beside[row], color, depth)
        alpha = _seam_alpha(pixel, entry_slab, alpha, beside_share)
    # Transmittance in front of each entry: the product of (1 - alpha) of the entries before
    # it at its pixel, as a running sum of logs restarted at each pixel (alpha <= ALPHA_MAX < 1).
    log_keep = np.log1p(-alpha)
    running = np.cumsum(log_keep)
    first = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]][: len(pixel)])
    start = np.repeat(running[first] - log_keep[first], np.diff(np.r_[first, len(pixel)]))
    weight = np.exp(running - log_keep - start) * alpha  # T α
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


def _sum_slabs(pixel: np.ndarray, slab: np.ndarray, w: np.ndarray, beside: np.ndarray,
               color: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, ...]:
    """Fragments ordered per pixel (draw order within it) -> entries: a sharp splat's fragment
    (slab -1) stays one entry with its alpha (w, γ = 1 there), the run of fragments of one slab
    at a pixel becomes one entry (min(Σ w, ALPHA_MAX), Σ w c / Σ w, Σ w z / Σ w); with each
    entry its slab and the share of it beside the previous slab, Σ w t / Σ w (t: ``beside``)."""
    single = slab < 0
    opens = np.r_[True, (pixel[1:] != pixel[:-1]) | (slab[1:] != slab[:-1])] | single
    entry = np.cumsum(opens) - 1
    count = int(entry[-1]) + 1 if len(entry) else 0
    total = np.bincount(entry, w, minlength=count)
    safe = np.maximum(total, 1e-300)[:, None]
    summed_color = np.stack([np.bincount(entry, w * color[:, c], minlength=count)
                             for c in range(3)], axis=1) / safe
    summed_depth = np.bincount(entry, w * depth, minlength=count) / safe[:, 0]
    beside_share = np.clip(np.bincount(entry, w * beside, minlength=count) / safe[:, 0], 0.0, 1.0)
    keep = total > 0.0  # the resolve pass discards a pixel whose slab sums to 0
    return (pixel[opens][keep], slab[opens][keep], np.minimum(total, ALPHA_MAX)[keep],
            beside_share[keep], summed_color[keep], summed_depth[keep])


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
