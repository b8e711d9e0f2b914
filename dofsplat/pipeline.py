"""Decisions shared by the GL renderer and the NumPy reference: which views a method renders and
how many surface layers a view needs ("compute only what the scene requires")."""

from dofsplat.constants import DEFAULT_LAYER_CAP
from dofsplat.frame import Frame, lens_samples, make_frame
from dofsplat.scene import Scene

import numpy as np


def scene_is_opaque(scene: Scene) -> bool:
    return all(
        m.opacity >= 1.0 and (len(m.surfels) == 0 or float(m.surfels.alpha.min()) >= 1.0)
        for m in scene.models
    )


def layer_budget(scene: Scene, frame: Frame) -> int:
    """Surface layers to peel for one view: ``render.layers`` when the user set it; otherwise
    one for an opaque view without CoC blur (the front surface is all there is to see) and
    DEFAULT_LAYER_CAP where the lens blurs or something is transparent. Peeling stops earlier
    when a layer comes out empty."""
    if scene.render.layers is not None:
        return scene.render.layers
    if not frame.blurred and scene_is_opaque(scene):
        return 1
    return DEFAULT_LAYER_CAP


def method_frames(scene: Scene, anchor: np.ndarray, method: str, samples: int) -> list[Frame]:
    """The views a method averages: the centre view with CoC blur for "splat" (and the pinhole
    view under "postfilter"), ``samples`` sheared lens-sample views for "accum"."""
    if method == "accum" and scene.lens.aperture_radius > 0.0:
        offsets = lens_samples(samples) * scene.lens.aperture_radius
        return [make_frame(scene, anchor, tuple(o), with_coc=False) for o in offsets]
    return [make_frame(scene, anchor, with_coc=method == "splat")]
