"""Pinhole camera and thin lens (DESIGN §1): view matrix, focal length in pixels, CoC radius."""

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pyrr

from dofsplat.constants import DEFAULT_KAPPA


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking from ``position`` at ``look_at``; image ``width`` x ``height``."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    look_at: tuple[float, float, float] = (0.0, 0.0, -1.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y: float = 40.0  # degrees, vertical
    width: int = 320
    height: int = 240
    near: float = 0.05
    far: float = 1000.0

    @property
    def eta(self) -> float:
        """Focal length in pixels: eta = H / (2 tan(fov_y / 2))."""
        return self.height / (2.0 * math.tan(math.radians(self.fov_y) / 2.0))

    def view_matrix(self) -> np.ndarray:
        """World -> view (eye) 4x4 matrix, column-vector convention (v_eye = M @ v_world)."""
        # pyrr returns the row-vector (transposed) form; transpose to the column convention.
        m = pyrr.matrix44.create_look_at(
            np.asarray(self.position, np.float64),
            np.asarray(self.look_at, np.float64),
            np.asarray(self.up, np.float64),
            dtype=np.float64,
        )
        return np.ascontiguousarray(m.T)


@dataclass(frozen=True)
class Lens:
    """Thin lens: aperture radius ``a`` (scene units; 0 = pinhole) focused at view depth ``P``."""

    aperture_radius: float = 0.0
    focus_distance: float = math.inf
    kappa: float = DEFAULT_KAPPA

    @property
    def inverse_focus(self) -> float:
        """1/P, 0 for focus at infinity (the form the CoC formula and the shaders use)."""
        return 0.0 if math.isinf(self.focus_distance) else 1.0 / self.focus_distance

    @property
    def is_pinhole(self) -> bool:
        return self.aperture_radius == 0.0


def coc_radius_px(view_depth: np.ndarray | float, camera: Camera, lens: Lens) -> np.ndarray:
    """Circle-of-confusion radius in pixels, R(z) = eta * a * |1/z - 1/P| (DESIGN §1)."""
    z = np.asarray(view_depth, np.float64)
    return camera.eta * lens.aperture_radius * np.abs(1.0 / z - lens.inverse_focus)


#: Points per batch of max_coc_radius_px (bounded float64 temporaries at 10^7 points).
COC_BATCH = 1 << 20


def max_coc_radius_px(positions: Iterable[np.ndarray], eye_from_positions: np.ndarray,
                      camera: Camera, lens: Lens,
                      depth_extent: tuple[float, float] | None = None) -> float:
    """The largest CoC radius (px) of the points in ``positions`` ((N, 3) arrays, taken to eye
    space by the 4x4 ``eye_from_positions``) that project into the camera's image between its
    near and far planes; 0 when there are none. The CoC grows monotonically away from the focus
    plane on either side, so it is the larger of the nearest and the farthest such point's:
    ``depth_extent`` (from :func:`depth_extent_in_view`, which depends on the geometry and
    the camera but not on the lens) saves the pass over the points."""
    if lens.aperture_radius == 0.0:
        return 0.0  # a pinhole: no CoC anywhere (the pass over the points cost 7 % of a frame)
    nearest, farthest = depth_extent or depth_extent_in_view(positions, eye_from_positions,
                                                             camera)
    if nearest > farthest:
        return 0.0
    return float(coc_radius_px(np.array([nearest, farthest]), camera, lens).max())


def depth_extent_in_view(positions: Iterable[np.ndarray], eye_from_positions: np.ndarray,
                         camera: Camera) -> tuple[float, float]:
    """(nearest, farthest) view depth of the points that project into the camera's image
    between its near and far planes; (inf, -inf) when there are none."""
    m = eye_from_positions
    half_tan = 0.5 * np.array([camera.width, camera.height]) / camera.eta  # |x / z| in the image
    nearest, farthest = math.inf, -math.inf
    for points in positions:
        for start in range(0, len(points), COC_BATCH):
            eye = points[start : start + COC_BATCH].astype(np.float64) @ m[:3, :3].T + m[:3, 3]
            z = -eye[:, 2]
            in_view = (z >= camera.near) & (z <= camera.far)
            in_view &= np.all(np.abs(eye[:, :2]) <= half_tan * z[:, None], axis=1)
            if in_view.any():
                nearest = min(nearest, float(z[in_view].min()))
                farthest = max(farthest, float(z[in_view].max()))
    return nearest, farthest
