"""NumPy twin of the postfilter pass (``shaders/postfilter.frag``, ``dofsplat.gl.postfilter``).

Method "postfilter" blurs the pinhole image per pixel by the CoC of its depth: a scatter-as-gather
where neighbour j contributes to pixel i when its own CoC disc (soft 1-px edge) covers i, with
weight cover / disc area so that every neighbour spreads the same energy, and a neighbour behind
i uses min(R_j, R_i) (the usual rule against a blurred background smearing over a sharp
foreground). The result is the weighted mean. Buffers are (H, W, C) in GL orientation.

The GPU bounds each pixel's loop by a per-tile window; a neighbour outside it cannot reach the
pixel, so this twin loops over the offsets of one global window and gets the same image.
"""

import math

import numpy as np

from dofsplat.constants import (
    EMPTY_COVERAGE,
    POSTFILTER_MAX_RADIUS_PX,
    POSTFILTER_MIN_RADIUS_PX,
)
from dofsplat.disc_gather import disc_cover
from dofsplat.scene.camera import Lens
from dofsplat.view import View


def disc_area(radius: np.ndarray) -> np.ndarray:
    """Lattice area of the soft-edged disc: pi r^2 plus the constant that makes the smallest
    disc (r = 1/2, the pixel itself) weigh exactly 1; within 4 % of the sum of disc_cover over
    the pixel lattice at every radius, 0.1 % above 10 px."""
    return math.pi * radius * radius + (1.0 - 0.25 * math.pi)


def postfilter_coc(color_weight: np.ndarray, depth_opacity_range: np.ndarray, view: View,
                   lens: Lens) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel (inverse view depth, CoC radius in px), each (H, W).

    Depth is the first layer's sum rho z / sum rho; a pixel without a surface (coverage below
    EMPTY_COVERAGE) is background at infinite depth, inverse depth 0. The radius is
    eta * a * |1/z - 1/P| clamped to [POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX].
    ``view`` gives the focal length: the pinhole frame's own CoC factor is 0.
    """
    weight = color_weight[..., 3].astype(np.float64)
    present = weight >= EMPTY_COVERAGE
    depth_sum = np.where(present, depth_opacity_range[..., 0], 1.0)
    inverse_depth = np.where(present, weight / depth_sum, 0.0)
    radius = view.eta * lens.aperture_radius * np.abs(inverse_depth - lens.inverse_focus)
    return inverse_depth, np.clip(radius, POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX)


def postfilter_pass(image: np.ndarray, color_weight: np.ndarray,
                    depth_opacity_range: np.ndarray, view: View, lens: Lens) -> np.ndarray:
    """The blurred ``image`` (H, W, 4) float64, alpha blurred like the colour.

    Vectorised over pixels; loops over the integer offsets d with |d| < R_max + 1/2 (the only
    ones a disc can reach). Neighbours outside the image contribute nothing.
    """
    image = np.asarray(image, np.float64)
    inverse_depth, radius = postfilter_coc(color_weight, depth_opacity_range, view, lens)
    h, w = radius.shape
    window = float(radius.max())
    reach2 = (window + 0.5) ** 2
    k = math.ceil(window + 0.5) - 1
    total = np.zeros((h, w, 4))
    weight_sum = np.zeros((h, w))
    for dy in range(-min(k, h - 1), min(k, h - 1) + 1):
        for dx in range(-min(k, w - 1), min(k, w - 1) + 1):
            if dx * dx + dy * dy >= reach2:
                continue
            # Centre pixels i whose neighbour j = i + d lies in the image.
            ci = (slice(max(0, -dy), h - max(0, dy)), slice(max(0, -dx), w - max(0, dx)))
            nj = (slice(max(0, dy), h - max(0, -dy)), slice(max(0, dx), w - max(0, -dx)))
            behind = inverse_depth[nj] < inverse_depth[ci]
            r = np.where(behind, np.minimum(radius[nj], radius[ci]), radius[nj])
            weight = disc_cover(math.sqrt(dx * dx + dy * dy), r) / disc_area(r)
            total[ci] += weight[..., None] * image[nj]
            weight_sum[ci] += weight
    # The centre pixel always contributes (radius >= 1/2, cover 1), so weight_sum > 0.
    return total / weight_sum[..., None]
