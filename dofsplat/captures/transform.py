"""Placing a capture in a scene: model -> world by a rotation, a uniform scale and a
translation, as ``[[model]]`` places surfels (``p' = R (s p) + t``).

The view-dependent colours turn with the model: each degree's coefficients are mixed by the
rotation's matrix on that degree's harmonics (harmonics of one degree are closed under
rotation), so the setup stage evaluates a placed capture's colours with world directions and
never needs the model's frame. The matrix is found by least squares on a fixed set of
directions, where the fit is exact up to rounding (no Wigner-D recursions to get the signs of
the 3DGS convention wrong).
"""

import numpy as np

from dofsplat.captures import Capture
from dofsplat.captures.rotation import matrix_to_quaternion, quaternion_to_matrix
from dofsplat.captures.sh import sh_basis, sh_degree

#: Directions the per-degree rotation matrices are fitted on: a Fibonacci sphere of 64 points
#: (at degree 3, 7 unknowns per row: amply determined).
_FIT_DIRECTIONS = 64


def _fit_directions() -> np.ndarray:
    i = np.arange(_FIT_DIRECTIONS) + 0.5
    z = 1 - 2 * i / _FIT_DIRECTIONS
    azimuth = i * np.pi * (3 - np.sqrt(5))
    ring = np.sqrt(1 - z * z)
    return np.stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z], axis=1)


def rotate_sh(sh: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Coefficients (N, K, 3) of colours turned by the (3, 3) rotation matrix: the result seen
    along R·d is the original seen along d."""
    sh = np.asarray(sh)
    degree = sh_degree(sh.shape[1])
    d = _fit_directions()
    basis = sh_basis(d, degree)  # Y(d)
    turned = sh_basis(d @ np.asarray(rotation, np.float64), degree)  # Y(Rᵀ d), row-wise
    out = np.empty(sh.shape, np.float64)
    for l in range(degree + 1):  # noqa: E741 (the degree's usual name)
        band = slice(l * l, (l + 1) * (l + 1))
        # Y_band(Rᵀ d) = Y_band(d) · mix: the new coefficients are mix · the old ones.
        mix = np.linalg.lstsq(basis[:, band], turned[:, band], rcond=None)[0]
        out[:, band] = np.einsum("jk,nkc->njc", mix, sh[:, band].astype(np.float64))
    return out.astype(sh.dtype)


def transform_capture(capture: Capture, rotation: np.ndarray, scale: float = 1.0,
                      translate: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Capture:
    """Model -> world: positions R (s p) + t, each Gaussian's axes turned by R, its scales
    times s (> 0), its colours turned with it (:func:`rotate_sh`). ``rotation`` must be a proper
    rotation matrix (a mirror would turn the quaternions' handedness)."""
    r = np.asarray(rotation, np.float64)
    if not (np.allclose(r @ r.T, np.eye(3), atol=1e-9) and np.linalg.det(r) > 0):
        raise ValueError("rotation must be a proper rotation matrix (orthonormal, det +1)")
    if not scale > 0:
        raise ValueError(f"scale must be > 0, not {scale}")
    position = (capture.position * scale) @ r.T + np.asarray(translate, np.float64)
    if np.array_equal(r, np.eye(3)):  # not turned (most models): no fit, no rounding
        rotation, sh = capture.rotation.copy(), capture.sh.copy()
    else:
        rotation = matrix_to_quaternion(r @ quaternion_to_matrix(capture.rotation))
        sh = rotate_sh(capture.sh, r)
    return Capture(position, capture.scale * scale, rotation, capture.opacity.copy(), sh,
                   capture.kind)
