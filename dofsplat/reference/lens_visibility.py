"""NumPy twins of the lens-visibility weight of a blurred opaque view
(dofsplat.pipeline.uses_lens_visibility): the pinhole front layer it samples
(``LensVisibilityPass.pinhole_front_layer``) and the weight of each splat
(shaders/lens_visibility.glsl, applied by the accumulation pass's splat_quad.vert).

The layers composite the blurred light of a splat that the pinhole view hides (a floor behind a
box) under the nearer surface's blurred fringe. Where both lie on the same side of the focus
plane and the hidden one is blurred more, the rays that would carry its light to a pixel past
that fringe are the ones the nearer surface stops, so the lens shows almost none of it. Lens
point t carries the splat's light to the pixel centre + rho_s t and crosses the nearer
surface's depth at centre + (rho_s - rho_f) t (rho: signed CoC radius, px; s the splat, f the
nearer surface at its centre in the pinhole view), so 32 taps t of the lens give "seen by the
lens", 1 - the mean front coverage of what lies nearer there (a hidden splat the lens sees
around the edge keeps part of its weight, one deep behind keeps none; within a few px of
|rho_s - rho_f| its share grows, LENS_VISIBILITY_RAMP_PX, as the light falls under the nearer
surface's blurred fringe that "over" already applies). Behind a sharp surface the blocked light
is what would land on that surface, which "over" already hides: there the weight is "past
over", the light let past the surface over the light "over" lets past it (the front coverage at
the pixels centre + rho_s t). It blends from the one to the other as |rho_f| / |rho_s| grows to
LENS_VISIBILITY_BLURRED_RATIO. Splats in focus, or hidden behind a surface across the focus (a
blurred card in front of a sharp wall), keep their weight: there "over" is already right. Taps
beyond the image read its nearest edge pixel.
"""

import numpy as np

from dofsplat.constants import (
    GOLDEN_ANGLE,
    HIDDEN_DEPTH_FRACTION,
    LENS_VISIBILITY_BLURRED_RATIO,
    LENS_VISIBILITY_RAMP_PX,
    LENS_VISIBILITY_TAPS,
)
from dofsplat.reference.passes import accumulation_pass, rasterize, visibility_pass
from dofsplat.screen_splats import ScreenSplats
from dofsplat.view import View


def disc_taps(count: int = LENS_VISIBILITY_TAPS) -> np.ndarray:
    """(count, 2) points spread evenly over the unit disc: a Fibonacci spiral, as
    lens_visibility.glsl's disc_tap()."""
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
    rho_splat, rho_front, limit = rho_splat[index], rho_front[index], limit[index]
    x, y = centre[index, 0], centre[index, 1]

    def nearer_coverage(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        return at(coverage, x + dx, y + dy) * (at(depth, x + dx, y + dy) < limit)

    # Lens point t (unit disc) carries the splat's light to the pixel centre + rho_splat t,
    # past the nearer surface's depth at centre + (rho_splat - rho_front) t.
    seen = np.zeros(len(index))
    under_over = np.zeros(len(index))
    for tx, ty in disc_taps():
        seen += 1.0 - nearer_coverage((rho_splat - rho_front) * tx, (rho_splat - rho_front) * ty)
        under_over += 1.0 - nearer_coverage(rho_splat * tx, rho_splat * ty)
    past_over = np.where(under_over > 0, np.minimum(seen / np.maximum(under_over, 1e-30), 1.0),
                         1.0)
    share = np.minimum(np.abs(rho_splat - rho_front) / LENS_VISIBILITY_RAMP_PX, 1.0)
    seen_by_lens = 1.0 - share * (1.0 - seen / LENS_VISIBILITY_TAPS)
    blurred = np.minimum(np.abs(rho_front) / (LENS_VISIBILITY_BLURRED_RATIO * np.abs(rho_splat)),
                         1.0)
    weight = np.ones(len(z))
    weight[index] = past_over + blurred * (seen_by_lens - past_over)
    return weight
