"""The view depth of the nearest surface at each pixel, for click-to-focus and the focus
overlays: the pinhole view's (the same view without lens blur; ``Renderer.view_depth``), kept
while the camera stays where it is (the lens does not move the surfaces)."""


import numpy as np

from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.scene.overrides import apply_overrides

#: Click-to-focus on an empty pixel takes the nearest covered one within this many pixels.
PICK_RADIUS_PX = 2


def depth_map(renderer: Renderer, scene: Scene) -> np.ndarray:
    """(H, W) view depth of the nearest surface (rows top down), NaN where there is none."""
    pinhole = apply_overrides(scene, aperture_radius=0.0, layers=1)
    view = renderer.views(pinhole, "postfilter")[0]  # the pinhole centre view
    return renderer.view_depth(pinhole, view)


def depth_near(depth: np.ndarray, x: int, y: int, radius: int = PICK_RADIUS_PX) -> float | None:
    """The depth at pixel (x, y) (y down), or at the nearest covered pixel within ``radius``;
    None where there is none."""
    h, w = depth.shape
    best = None
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            r, c = y + dy, x + dx
            if 0 <= r < h and 0 <= c < w and not np.isnan(depth[r, c]):
                d2 = dx * dx + dy * dy
                if best is None or d2 < best[0]:
                    best = (d2, float(depth[r, c]))
    return None if best is None else best[1]


def _depth_key(scene: Scene) -> tuple:
    """What the depth map depends on: the camera, the models and the level of detail."""
    render = scene.render
    return (scene.camera, render.lod, render.lod_footprint_px, *(id(m) for m in scene.models))


class DepthCache:
    """The depth map of the last view asked for."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._depth: np.ndarray | None = None

    def get(self, renderer: Renderer, scene: Scene) -> np.ndarray:
        key = _depth_key(scene)
        if key != self._key:
            self._depth = depth_map(renderer, scene)
            self._key = key
        return self._depth

    def cached(self, scene: Scene) -> np.ndarray | None:
        """The depth map if it is this view's, else None (no rendering)."""
        return self._depth if _depth_key(scene) == self._key else None
