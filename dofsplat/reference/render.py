"""The reference renderer: the layer loop (or the alpha compositing of captures) and the
methods, in NumPy."""

from dataclasses import dataclass, field, replace

import numpy as np

from dofsplat.constants import EMPTY_DEPTH
from dofsplat.pipeline import (
    alpha_slabs,
    depth_order,
    draw_list,
    guard_banded,
    layer_budget,
    method_views,
    pinhole_front_view,
    pinhole_of,
    unbounded_last_layer,
    uses_lens_visibility,
)
from dofsplat.reference.alpha import alpha_composite_pass
from dofsplat.reference.lens_visibility import (
    PinholeFront,
    lens_visibility_pass,
    pinhole_front_layer,
)
from dofsplat.reference.passes import (
    accumulation_pass,
    rasterize,
    resolve_pass,
    visibility_pass,
)
from dofsplat.reference.postfilter import postfilter_pass
from dofsplat.reference.setup import splat_setup
from dofsplat.scene import Scene
from dofsplat.screen_splats import ScreenSplats, model_material
from dofsplat.splats import SplatSet, scene_splats
from dofsplat.view import View


@dataclass
class ReferenceView:
    """Every stage's output for one view (buffers in GL orientation, row 0 at the bottom)."""

    screen: ScreenSplats
    layer_depths: list[np.ndarray] = field(default_factory=list)
    color_weights: list[np.ndarray] = field(default_factory=list)
    depth_opacity_ranges: list[np.ndarray] = field(default_factory=list)
    image: np.ndarray | None = None  # (H, W, 4), GL orientation
    #: alpha compositing: the depth target (sum T alpha z, 0, 0, A), GL orientation
    alpha_depth: np.ndarray | None = None
    #: With the lens-visibility weight (dofsplat.pipeline.uses_lens_visibility): the pinhole
    #: front layer, and the weight of each row of ``screen``
    pinhole_front: PinholeFront | None = None
    lens_visibility: np.ndarray | None = None


def screen_splats(splat_set: SplatSet, view: View) -> ScreenSplats:
    """The setup stage for the records the view draws (its draw list), model by model."""
    draw = draw_list(splat_set, view)
    parts = [
        splat_setup(splat_set.splats[draw.indices[r.first : r.first + r.count]], view,
                    model_material(r.model))
        for r in draw.ranges
    ]
    return ScreenSplats.concatenate(parts) if parts else splat_setup(splat_set.splats[:0], view)


def alpha_order(splat_set: SplatSet, view: View) -> np.ndarray:
    """The records an alpha view draws, in its drawing order (nearest first)."""
    return depth_order(splat_set, draw_list(splat_set, view).indices, view)


def alpha_screen_splats(splat_set: SplatSet, view: View,
                        order: np.ndarray | None = None) -> ScreenSplats:
    """The setup stage for the records an alpha view draws, in its drawing order (``order``,
    alpha_order() where None): the rows alpha_composite_pass composites in order."""
    if order is None:
        order = alpha_order(splat_set, view)
    sh = None if splat_set.sh is None else splat_set.sh[order]
    return splat_setup(splat_set.splats[order], view, sh=sh)


def render_view(scene: Scene, splat_set: SplatSet, view: View) -> ReferenceView:
    """One view through the layer loop: peel until the budget is spent or a layer is empty,
    a blurred opaque view's kernels weighted by their lens visibility (from its pinhole front
    layer, dofsplat.reference.lens_visibility); in alpha compositing, sort and composite (a
    blurred view by depth slabs, whose pinhole coverage comes from the same splats set up
    without CoC)."""
    if view.alpha_compositing:
        order = alpha_order(splat_set, view)
        screen = alpha_screen_splats(splat_set, view, order)
        slabs = pinhole_frags = None
        if view.blurred:
            slabs = alpha_slabs(splat_set, order, view)
            # The same camera, so the same order; over the slabs' guard band.
            pinhole = guard_banded(pinhole_of(view), slabs.guard_px)
            pinhole_frags = rasterize(alpha_screen_splats(splat_set, pinhole, order), pinhole)
        image, depth = alpha_composite_pass(rasterize(screen, view), screen, view,
                                            np.asarray(scene.render.background), slabs,
                                            pinhole_frags)
        return ReferenceView(screen, image=image, alpha_depth=depth)
    screen = screen_splats(splat_set, view)
    stages = ReferenceView(screen)
    drawn = screen
    if uses_lens_visibility(scene, view.blurred):
        front = pinhole_front_view(view)
        stages.pinhole_front = pinhole_front_layer(screen_splats(splat_set, front), front)
        stages.lens_visibility = lens_visibility_pass(screen, view, stages.pinhole_front)
        drawn = replace(screen, amplitude=screen.amplitude * stages.lens_visibility)
    frags = rasterize(drawn, view)
    previous = None
    budget = layer_budget(scene, view.blurred)
    unbounded = unbounded_last_layer(scene)
    for i in range(budget):
        if unbounded and i == budget - 1:  # every fragment the layers before did not take
            depth = np.full((view.height, view.width), EMPTY_DEPTH)
        else:
            depth = visibility_pass(frags, view, previous, bound_by_discs_only=budget == 1)
            if np.all(depth >= EMPTY_DEPTH):
                break
        cw, dor = accumulation_pass(frags, drawn, view, previous, depth)
        stages.layer_depths.append(depth)
        stages.color_weights.append(cw)
        stages.depth_opacity_ranges.append(dor)
        previous = depth
    stages.image = resolve_pass(
        stages.color_weights,
        stages.depth_opacity_ranges,
        view,
        np.asarray(scene.render.background),
        single_layer_resolve=budget == 1,
    )
    return stages


def render_reference(scene: Scene, method: str | None = None, samples: int | None = None):
    """The image (H, W, 4) float32, rows top to bottom, of ``scene`` by ``method``."""
    method = method or scene.render.method
    samples = samples or scene.render.samples
    splat_set = scene_splats(scene)
    views = method_views(scene, splat_set.anchor, method, samples)
    if method == "postfilter":
        pinhole = render_view(scene, splat_set, views[0])
        image = pinhole.image
        if pinhole.alpha_depth is not None:  # the alpha pass's depth holds weight and depth
            image = postfilter_pass(image, pinhole.alpha_depth, pinhole.alpha_depth, views[0],
                                    scene.lens)
        elif pinhole.color_weights:  # an empty view is the background: a blur leaves it as is
            image = postfilter_pass(image, pinhole.color_weights[0],
                                    pinhole.depth_opacity_ranges[0], views[0], scene.lens)
        return np.flipud(image).astype(np.float32)
    image = np.mean([render_view(scene, splat_set, v).image for v in views], axis=0)
    return np.flipud(image).astype(np.float32)
