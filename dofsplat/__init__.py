"""dofsplat: EWA surface splatting with fast, physically plausible depth of field.

    import dofsplat
    scene = dofsplat.load_scene("scenes/default.toml")
    image = dofsplat.render(scene, aperture_radius=0.05)   # (H, W, 4) float32, linear RGBA

``Renderer`` keeps its GL context and the uploaded splats across frames; ``dofsplat.reference``
is the NumPy twin of every GPU stage.
"""

import numpy as np

from dofsplat.errors import DofsplatError
from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene

__all__ = [
    "DEFAULT_SCENE_PATH",
    "DofsplatError",
    "Renderer",
    "Scene",
    "apply_overrides",
    "load_scene",
    "render",
]

_shared_renderer: Renderer | None = None


def render(scene: Scene, **overrides) -> np.ndarray:
    """Render ``scene`` (with overrides such as ``aperture_radius=0.1, method="accum"``) on a
    shared headless renderer; returns an (H, W, 4) float32 linear RGBA array, rows top down."""
    global _shared_renderer
    if _shared_renderer is None:
        _shared_renderer = Renderer()
    return _shared_renderer.render(apply_overrides(scene, **overrides))
