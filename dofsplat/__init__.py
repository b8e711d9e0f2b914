"""dofsplat: EWA surface splatting with fast, physically plausible depth of field.

    import dofsplat
    scene = dofsplat.load_scene("scenes/default.toml")
    image = dofsplat.render(scene, aperture_radius=0.05)   # (H, W, 4) float32, linear RGBA
    dofsplat.save_image("out.png", image)                   # or out.exr: linear float RGBA

``Renderer`` keeps its GL context and the uploaded splats across frames; ``dofsplat.reference``
is the NumPy twin of every GPU stage.
"""

import os
from pathlib import Path

import numpy as np

from dofsplat.errors import DofsplatError, DofsplatWarning
from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene
from dofsplat.scene.overrides import apply_overrides
from dofsplat.version import VERSION as __version__

__all__ = [
    "DEFAULT_SCENE_PATH",
    "DofsplatError",
    "DofsplatWarning",
    "Renderer",
    "Scene",
    "__version__",
    "apply_overrides",
    "load_scene",
    "render",
    "save_image",
]

_shared_renderer: Renderer | None = None


def render(scene: Scene, **overrides) -> np.ndarray:
    """Render ``scene`` (with overrides such as ``aperture_radius=0.1, method="accum"``) on a
    shared headless renderer; returns an (H, W, 4) float32 linear RGBA array, rows top down."""
    global _shared_renderer
    if _shared_renderer is None:
        _shared_renderer = Renderer()
    return _shared_renderer.render(apply_overrides(scene, **overrides))


def save_image(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an (H, W, 4) linear float RGBA image, rows top down (as ``render`` returns it),
    by the extension: ``.png`` sRGB-encoded 8-bit RGB, ``.exr`` linear float RGBA. Atomic (a
    temporary file renamed over ``path``): a failure never leaves a half-written file. Returns
    the path; errors are one-line DofsplatErrors naming it."""
    from dofsplat.image_io import write_image  # OpenImageIO: imported when first needed

    return write_image(path, image)
