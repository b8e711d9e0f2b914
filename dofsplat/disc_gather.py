"""The soft-edged CoC disc that an image-space gather spreads a pixel over (the postfilter's and
a blurred alpha view's depth slabs'), and the lattice area that makes such a disc spread
exactly its pixel's energy, shared by the GL passes (the table uploaded as a texture) and their
NumPy twins (sampled the same way).

A pixel j of CoC radius R spreads over pixel i with weight cover(|i - j|, R) / S(R), where
cover is 1 inside R - 1/2, 0 beyond R + 1/2 and linear between (a 1-px edge, so that the blur
does not alias as R varies), and S(R) the sum of cover over the pixel lattice. S(R) is πR² to
within a few per cent, but an unnormalised gather (a slab's coverage, which must stay 1 inside
a surface) needs it exactly: it is tabulated on a DISC_AREA_STEP grid of radii from
POSTFILTER_MIN_RADIUS_PX (S = 1, the pixel itself) to POSTFILTER_MAX_RADIUS_PX and
interpolated linearly (S is piecewise linear in R, its kinks far denser than the grid at large
R; the interpolated S is within 0.5 % of the exact sum at every radius, 0.07 % above 3 px).

A depth slab's gather runs on a pyramid of its pinhole image (level l: texels of 2^l pixels a
side, each the sum of four of the level below): a pixel of CoC radius R spreads from level
max(0, floor(log2(R / ALPHA_SLAB_LEVEL_RADIUS_PX))), moving up over the last
ALPHA_SLAB_LEVEL_BLEND octave of a level (level_up_share), up to the slab's top level
(slab_top_level), so that no disc is wider than 2 ALPHA_SLAB_LEVEL_RADIUS_PX texels.
"""

from functools import cache

import numpy as np

from dofsplat.constants import (
    ALPHA_SLAB_LEVEL_BLEND,
    ALPHA_SLAB_LEVEL_RADIUS_PX,
    DISC_AREA_STEP,
    POSTFILTER_MAX_RADIUS_PX,
    POSTFILTER_MIN_RADIUS_PX,
)


def disc_cover(dist: np.ndarray | float, radius: np.ndarray | float) -> np.ndarray:
    """Weight of a CoC disc at distance ``dist`` from its centre: 1 inside radius - 1/2, 0
    beyond radius + 1/2, linear between."""
    return np.clip(np.asarray(radius) + 0.5 - dist, 0.0, 1.0)


def exact_lattice_area(radius: float) -> float:
    """The exact sum of disc_cover over the pixel lattice around a pixel centre."""
    reach = int(np.ceil(radius + 0.5))
    offsets = np.arange(-reach, reach + 1, dtype=np.float64)
    dist = np.hypot(offsets[:, None], offsets[None, :])
    return float(disc_cover(dist, radius).sum())


@cache
def lattice_area_table() -> np.ndarray:
    """S(R) at R = POSTFILTER_MIN_RADIUS_PX + k DISC_AREA_STEP, up to POSTFILTER_MAX_RADIUS_PX
    (float32: what the GL texture holds)."""
    count = round((POSTFILTER_MAX_RADIUS_PX - POSTFILTER_MIN_RADIUS_PX) / DISC_AREA_STEP) + 1
    radii = POSTFILTER_MIN_RADIUS_PX + DISC_AREA_STEP * np.arange(count)
    table = np.array([exact_lattice_area(r) for r in radii], np.float32)
    table.flags.writeable = False
    return table


def lattice_area(radius: np.ndarray) -> np.ndarray:
    """S(R) from the table, linear between its entries (twin of lattice_area() in
    shaders/disc_gather.glsl), R clamped to the table's range."""
    table = lattice_area_table().astype(np.float64)
    at = (np.clip(radius, POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX)
          - POSTFILTER_MIN_RADIUS_PX) / DISC_AREA_STEP
    low = np.minimum(np.floor(at).astype(np.int64), len(table) - 2)
    frac = at - low
    return table[low] * (1.0 - frac) + table[low + 1] * frac


def slab_top_level(reach_px: float) -> int:
    """The coarsest pyramid level a slab whose largest CoC radius is ``reach_px`` gathers
    from: the first where that radius is at most 2 ALPHA_SLAB_LEVEL_RADIUS_PX texels."""
    return max(0, int(np.ceil(np.log2(max(reach_px, 1e-300) / (2.0 * ALPHA_SLAB_LEVEL_RADIUS_PX)))))


def level_up_share(radius_px: np.ndarray, level: int, top_level: int) -> np.ndarray:
    """The share of a level's texel (CoC radius ``radius_px`` px) that moves up to the next
    level: 0 below the last ALPHA_SLAB_LEVEL_BLEND octave of the level's radii, rising
    linearly to 1 at its end (twin of level_up_share() in shaders/disc_gather.glsl); 0 at the
    top level."""
    if level >= top_level:
        return np.zeros_like(np.asarray(radius_px, np.float64))
    octave = np.log2(np.asarray(radius_px) / ALPHA_SLAB_LEVEL_RADIUS_PX) - (level + 1)
    return np.clip(octave / ALPHA_SLAB_LEVEL_BLEND + 1.0, 0.0, 1.0)


def level_sizes(size: tuple[int, int], top_level: int) -> list[tuple[int, int]]:
    """(width, height) of each pyramid level of an image of ``size``, level 0 first: each
    half the one below, rounded up (a partial texel sums what it covers)."""
    sizes = [size]
    for _ in range(top_level):
        sizes.append(((sizes[-1][0] + 1) // 2, (sizes[-1][1] + 1) // 2))
    return sizes
