"""Where the focus lies: the signed circle of confusion of each pixel and the depth of field.

Both come from the thin lens of :mod:`dofsplat.scene.camera` (R(z) = eta a |1/z - 1/P|, in
pixels): the sign says on which side of the focus plane a surface lies (positive in front of
it, nearer than P), and the depth of field for a CoC threshold c is where R(z) <= c:
1/z within c / (eta a) of 1/P.
"""

import math

import numpy as np

from dofsplat.scene.camera import Camera, Lens, coc_radius_px


def signed_coc_px(depth: np.ndarray, camera: Camera, lens: Lens) -> np.ndarray:
    """The CoC radius (px) at view depths ``depth``, positive in front of the focus plane,
    negative behind it; NaN where the depth is NaN (no surface)."""
    z = np.asarray(depth, np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        radius = coc_radius_px(z, camera, lens)
        return np.where(1.0 / z >= lens.inverse_focus, radius, -radius)


def depth_of_field(camera: Camera, lens: Lens, coc_px: float) -> tuple[float, float]:
    """The near and far limits of acceptable sharpness (view depths where the CoC radius is at
    most ``coc_px``); the far limit is inf beyond the hyperfocal distance, and a pinhole is
    sharp from 0 to inf."""
    if lens.aperture_radius <= 0.0:
        return 0.0, math.inf
    spread = coc_px / (camera.eta * lens.aperture_radius)  # in dioptres, each side of 1/P
    near = 1.0 / (lens.inverse_focus + spread)
    far_inverse = lens.inverse_focus - spread
    return near, (1.0 / far_inverse if far_inverse > 0.0 else math.inf)
