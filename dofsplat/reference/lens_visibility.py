"""NumPy twins of the lens-visibility weight of a blurred view of surfels
(dofsplat.pipeline.uses_lens_visibility): the pinhole front layer it samples
(``LensVisibilityPass.pinhole_front_layer``) and the weight of each splat
(shaders/lens_visibility.glsl, applied by the accumulation pass's splat_quad.vert).

A splat hidden just behind the front surface at its centre (within SAME_LAYER_COC_EXTENTS of
its CoC: a box's bottom face under its top face) falls into that surface's layer, where no
"over" hides it, and its weight is the light the lens lets past that surface in full. Deeper
behind, the layers separate the two, and:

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
beyond the image read its nearest edge pixel. What the front stops is its coverage times its
mean opacity (a glass piece stops a third of the light behind it).
"""

from typing import NamedTuple

import numpy as np

from dofsplat.constants import (
    GOLDEN_ANGLE,
    HIDDEN_DEPTH_FRACTION,
    LENS_VISIBILITY_BLURRED_RATIO,
    LENS_VISIBILITY_RAMP_PX,
    LENS_VISIBILITY_TAPS,
    SAME_LAYER_COC_EXTENTS,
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


class PinholeFront(NamedTuple):
    """The pinhole front layer, (H, W) each in GL orientation: its sum rho clamped to [0, 1],
    its mean view depth (inf where nothing is), mean same-surface merge range and mean
    opacity (0 there)."""

    coverage: np.ndarray
    depth: np.ndarray
    merge_range: np.ndarray
    opacity: np.ndarray


def pinhole_front_layer(pinhole_screen: ScreenSplats, pinhole: View) -> PinholeFront:
    """The first layer of the pinhole view (dofsplat.pipeline.pinhole_front_view, its draw
    list set up as ``pinhole_screen``), of the fragments that bound it only: the faint tails
    of a surface's kernels beyond LAYER_BOUND_SIGMA join the layer of the surface behind them,
    whose mean depth they would make a blend of both (a sharp card's over its wall)."""
    frags = rasterize(pinhole_screen, pinhole)
    bound = visibility_pass(frags, pinhole, None)
    color_weight, depth_opacity_range = accumulation_pass(frags, pinhole_screen, pinhole, None,
                                                          bound, bounding_only=True)
    weight = depth_opacity_range[..., 3]

    def mean(channel: int, empty: float) -> np.ndarray:
        return np.divide(depth_opacity_range[..., channel], weight,
                         out=np.full(weight.shape, empty), where=weight > 0)

    return PinholeFront(np.clip(color_weight[..., 3], 0.0, 1.0), mean(0, np.inf), mean(2, 0.0),
                        mean(1, 0.0))


def lens_visibility_pass(screen: ScreenSplats, view: View, front: PinholeFront) -> np.ndarray:
    """(N,) each splat's weight, 1 where the rule does not apply. ``front``:
    pinhole_front_layer() of the same view (each tap reads its nearest pixel; what it stops is
    its coverage times its opacity)."""
    depth = front.depth
    blocked = front.coverage * front.opacity
    height, width = depth.shape
    centre, z = screen.center_px, screen.view_depth

    def at(field: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        column = np.clip(np.floor(x), 0, width - 1).astype(np.int64)
        row = np.clip(np.floor(y), 0, height - 1).astype(np.int64)
        return field[row, column]

    def signed_coc(view_depth: np.ndarray) -> np.ndarray:
        return view.coc_per_inverse_depth * (1.0 / view_depth - view.inverse_focus)

    def seen_by_taps(index: np.ndarray, radius: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """Of each splat ``index``, 32 lens taps' sum of 1 - what the front stops where it lies
        nearer than ``limit``, at the splat's centre + ``radius`` t."""
        x, y = centre[index, 0], centre[index, 1]
        seen = np.zeros(len(index))
        for tx, ty in disc_taps():
            px, py = x + radius * tx, y + radius * ty
            seen += 1.0 - at(blocked, px, py) * (at(depth, px, py) < limit)
        return seen

    front_z = at(depth, centre[:, 0], centre[:, 1])
    front_range = at(front.merge_range, centre[:, 0], centre[:, 1])
    rho_splat = signed_coc(np.maximum(z, view.near))
    rho_front = signed_coc(np.where(np.isfinite(front_z), front_z, 1.0))
    same_side = np.sign(rho_front) == np.sign(rho_splat)
    weight = np.ones(len(z))

    # Hidden just behind the front, within the reach of its own CoC: the blurred view's layers
    # take it into the front's layer, where no "over" hides it, so the weight is the light the
    # lens lets past the front in full (behind a box's top face, its bottom face and the board).
    gap = z - front_z  # -inf where nothing is in front
    same_layer = (same_side & (gap > front_range)
                  & (gap < front_range + SAME_LAYER_COC_EXTENTS * np.abs(rho_splat) * z / view.eta))
    index = np.flatnonzero(same_layer)
    weight[index] = seen_by_taps(index, rho_splat[index] - rho_front[index],
                                 z[index] - front_range[index]) / LENS_VISIBILITY_TAPS

    # Hidden behind a nearer surface that is blurred less: the layers composite its light
    # under that surface's fringe.
    limit = z * (1.0 - HIDDEN_DEPTH_FRACTION)
    applies = (~same_layer & (front_z < limit) & same_side
               & (np.abs(rho_splat) > np.abs(rho_front)))
    index = np.flatnonzero(applies)
    rho_splat, rho_front, limit = rho_splat[index], rho_front[index], limit[index]
    # Lens point t (unit disc) carries the splat's light to the pixel centre + rho_splat t,
    # past the nearer surface's depth at centre + (rho_splat - rho_front) t.
    seen = seen_by_taps(index, rho_splat - rho_front, limit)
    under_over = seen_by_taps(index, rho_splat, limit)
    past_over = np.where(under_over > 0, np.minimum(seen / np.maximum(under_over, 1e-30), 1.0),
                         1.0)
    share = np.minimum(np.abs(rho_splat - rho_front) / LENS_VISIBILITY_RAMP_PX, 1.0)
    seen_by_lens = 1.0 - share * (1.0 - seen / LENS_VISIBILITY_TAPS)
    blurred = np.minimum(np.abs(rho_front) / (LENS_VISIBILITY_BLURRED_RATIO * np.abs(rho_splat)),
                         1.0)
    weight[index] = past_over + blurred * (seen_by_lens - past_over)
    return weight
