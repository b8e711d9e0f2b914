"""Gaussian-splat captures (3D Gaussian Splatting, 2D Gaussian Splatting, antimatter15 ``.splat``):
the data a capture holds, beside :mod:`dofsplat.surfels` for scanned surfels.

The flow: :mod:`dofsplat.captures.files` reads a file (PLY layouts in
:mod:`dofsplat.captures.ply`, 32-byte records in :mod:`dofsplat.captures.splat`) into a
:class:`Capture`; :mod:`dofsplat.captures.transform` places it in a scene;
:mod:`dofsplat.captures.sh` turns its spherical harmonics into display colours for a view;
:func:`display_to_linear` decodes those for the linear pipeline; :mod:`dofsplat.captures.samples`
writes procedural sample captures.
"""

from dataclasses import dataclass

import numpy as np

from dofsplat.captures.rotation import quaternion_to_matrix
from dofsplat.captures.sh import MAX_SH_DEGREE, padded_sh, sh_coefficient_count, sh_degree
from dofsplat.colour import srgb_to_linear

#: Where a capture came from: a 3DGS PLY (three scales), a 2DGS PLY (two; flat discs) or an
#: antimatter15 ``.splat`` file (three linear scales, degree-0 colour, 8-bit colour and rotation).
CAPTURE_KINDS = ("3dgs", "2dgs", "splat")


@dataclass
class Capture:
    """N anisotropic Gaussians as a splatting capture stores them.

    ``scale`` holds the standard deviations (scene units) along the three axes of the rotation
    (its columns); a 2DGS disc has a third scale of 0, a flat 3DGS Gaussian a tiny one.
    ``rotation`` is a unit quaternion, w first. ``sh`` holds the spherical-harmonic colour
    coefficients in the 3DGS convention (:mod:`dofsplat.captures.sh`): K = (degree + 1)²
    coefficients per colour channel, and the colour they give is a display (sRGB-encoded) value.

    Scales, rotations and opacities are float64 so that the logit, log and normalisation a file
    stores them through invert without loss; the coefficients, the bulk of a capture (48 numbers
    a splat at degree 3) and linear in the file, are float32 as the files hold them.
    """

    position: np.ndarray  # (N, 3) float64
    scale: np.ndarray  # (N, 3) float64, >= 0
    rotation: np.ndarray  # (N, 4) float64, unit quaternion (w, x, y, z)
    opacity: np.ndarray  # (N,) float64 in [0, 1]
    sh: np.ndarray  # (N, K, 3) float32, K = (degree + 1)²
    kind: str = "3dgs"

    def __post_init__(self) -> None:
        self.position = np.ascontiguousarray(self.position, dtype=np.float64).reshape(-1, 3)
        n = len(self.position)
        self.scale = np.ascontiguousarray(self.scale, dtype=np.float64).reshape(n, 3)
        self.rotation = np.ascontiguousarray(self.rotation, dtype=np.float64).reshape(n, 4)
        self.opacity = np.ascontiguousarray(self.opacity, dtype=np.float64).reshape(n)
        sh = np.ascontiguousarray(self.sh, dtype=np.float32)
        if sh.ndim != 3 or sh.shape[0] != n or sh.shape[2] != 3:
            raise ValueError(f"sh must be (N, K, 3) with N = {n}, not {sh.shape}")
        sh_degree(sh.shape[1])  # a ValueError for a count that is no degree
        self.sh = sh
        if self.kind not in CAPTURE_KINDS:
            raise ValueError(f"kind must be one of {CAPTURE_KINDS}, not {self.kind!r}")

    def __len__(self) -> int:
        return len(self.position)

    @property
    def degree(self) -> int:
        """The spherical-harmonic degree of the colours (0 to 3)."""
        return sh_degree(self.sh.shape[1])

    def copy(self) -> "Capture":
        """A capture with arrays of its own (a cached capture handed out must stay intact)."""
        return Capture(self.position.copy(), self.scale.copy(), self.rotation.copy(),
                       self.opacity.copy(), self.sh.copy(), self.kind)

    def subset(self, index: np.ndarray) -> "Capture":
        return Capture(self.position[index], self.scale[index], self.rotation[index],
                       self.opacity[index], self.sh[index], self.kind)

    @staticmethod
    def concatenate(parts: "list[Capture]") -> "Capture":
        """One capture of several of one kind; lower-degree colours are padded with zero
        coefficients (which add nothing) up to the highest degree among them."""
        if not parts:
            raise ValueError("nothing to concatenate (the kind of an empty capture is unknown)")
        kinds = {p.kind for p in parts}
        if len(kinds) > 1:
            raise ValueError(f"captures of different kinds ({' '.join(sorted(kinds))}) render "
                             "differently and cannot be one capture")
        count = sh_coefficient_count(max(p.degree for p in parts))
        sh = [padded_sh(p.sh, count) for p in parts]
        return Capture(
            np.concatenate([p.position for p in parts]),
            np.concatenate([p.scale for p in parts]),
            np.concatenate([p.rotation for p in parts]),
            np.concatenate([p.opacity for p in parts]),
            np.concatenate(sh),
            parts[0].kind,
        )

    def covariance(self) -> np.ndarray:
        """(N, 3, 3) world covariances R diag(s²) Rᵀ (R from the quaternions, s the scales)."""
        axes = quaternion_to_matrix(self.rotation) * self.scale[:, None, :]  # R diag(s)
        return axes @ axes.transpose(0, 2, 1)


def display_to_linear(display: np.ndarray) -> np.ndarray:
    """A capture's display colours (sRGB-encoded, as its own viewers show them) as linear RGB,
    by the project's sRGB decode. The SH colour of a view may exceed 1 (3DGS clamps only below
    0): such values are decoded by the same curve, not clipped, so clipping stays the caller's
    choice."""
    return srgb_to_linear(display)


__all__ = ["CAPTURE_KINDS", "MAX_SH_DEGREE", "Capture", "display_to_linear"]
