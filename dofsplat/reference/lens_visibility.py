"""NumPy twins of the lens-visibility weight of a blurred opaque view
(dofsplat.pipeline.uses_lens_visibility): the pinhole front layer it samples
(``LensVisibilityPass.pinhole_front_layer``) and the weight of each splat
(shaders/lens_visibility.glsl, applied by the accumulation pass's splat_quad.vert).

The layers composite the blurred light of a splat that the pinhole view hides (a floor behind a
box) under the nearer surface's blurred fringe. Where both lie on the same side of the focus
plane and the hidden one is blurred more, the rays that would carry its light to a pixel past
that fringe are the ones the nearer surface stops, so the lens shows almost none of it. Its
kernel is weighted by 1 - the mean pinhole coverage of what lies nearer, over a disc of radius
|rho_front - rho_splat| around its centre (rho: signed CoC radius, px; front: the nearer surface
at its centre): a hidden splat the lens sees around the edge keeps part of its weight, one deep
behind keeps none. Splats in focus, or hidden behind a surface across the focus (a blurred card
in front of a sharp wall), keep their weight: there "over" is already right. Within a few px of
the nearer surface's edge the hidden light falls under its blurred fringe, whose coverage "over"
already takes from it, so the weight's share grows with the disc's radius
(LENS_VISIBILITY_RAMP_PX).
"""

import numpy as np

from dofsplat.constants import (
    GOLDEN_ANGLE,
    HIDDEN_DEPTH_FRACTION,
    LENS_VISIBILITY_RAMP_PX,
    LENS_VISIBILITY_TAPS,
)
from dofsplat.reference.passes import accumulation_pass, rasterize, visibility_pass
from dofsplat.screen_splats import ScreenSplats
from dofsplat.view import View


def disc_taps(count: int = LENS_VISIBILITY_TAPS) -> np.ndarray:
    """(count, 2) points spread evenly over the unit disc: a Fibonacci spiral, as
    lens_visibility.glsl's tap()."""
    k = np.arange(count) + 0.5
    radius, angle = np.sqrt(k / count), k * GOLDEN_ANGLE
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def pinhole_front_layer(pinhole_screen: ScreenSplats,
                        pinhole: View) -> tuple[np.ndarray, np.ndarray]:
    """The first layer of the pinhole view (dofsplat.pipeline.pinhole_front_view, its draw
    list set up as ``pinhole_screen``) as (coverage, depth), (H, W) each in GL orientation: its
    sum rho clamped to [0, 1] and its mean view depth (inf where nothing is)."""
    frags = rasterize(pinhole_screen, pinhole)
    bound = visibility_pass(frags, pinhole, None)
    color_weight, depth_opacity_range = accumulation_pass(frags, pinhole_screen, pinhole, None,
                                                          bound)
    weight = depth_opacity_range[..., 3]
    depth = np.divide(depth_opacity_range[..., 0], weight, out=np.full(weight.shape, np.inf),
                      where=weight > 0)
    return np.clip(color_weight[..., 3], 0.0, 1.0), depth


def lens_visibility_pass(screen: ScreenSplats, view: View, coverage: np.ndarray,
                         depth: np.ndarray) -> np.ndarray:
    """(N,) each splat's weight, 1 where the rule does not apply. ``coverage`` and ``depth``:
    pinhole_front_layer() of the same view (each tap reads its nearest pixel)."""
    height, width = coverage.shape
    centre, z = screen.center_px, screen.view_depth

    def at(field: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        column = np.clip(np.floor(x), 0, width - 1).astype(np.int64)
        row = np.clip(np.floor(y), 0, height - 1).astype(np.int64)
        return field[row, column]

    def signed_coc(view_depth: np.ndarray) -> np.ndarray:
        return view.coc_per_inverse_depth * (1.0 / view_depth - view.inverse_focus)

    front = at(depth, centre[:, 0], centre[:, 1])
    limit = z * (1.0 - HIDDEN_DEPTH_FRACTION)
    hidden = front < limit  # inf (nothing in front) is never
    rho_splat = signed_coc(np.maximum(z, view.near))
    rho_front = signed_coc(np.where(hidden, front, 1.0))
    applies = (hidden & (np.sign(rho_front) == np.sign(rho_splat))
               & (np.abs(rho_splat) > np.abs(rho_front)))
    index = np.flatnonzero(applies)
    radius = np.abs(rho_front - rho_splat)[index]
    blocked = np.zeros(len(index))
    for tap in disc_taps():
        x = centre[index, 0] + radius * tap[0]
        y = centre[index, 1] + radius * tap[1]
        blocked += at(coverage, x, y) * (at(depth, x, y) < limit[index])
    weight = np.ones(len(z))
    share = np.minimum(radius / LENS_VISIBILITY_RAMP_PX, 1.0)
    weight[index] = 1.0 - share * blocked / LENS_VISIBILITY_TAPS
    return weight
