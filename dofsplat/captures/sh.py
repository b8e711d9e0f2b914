"""Real spherical harmonics up to degree 3 in the convention of 3D Gaussian Splatting.

The 3DGS reference (graphdeco-inria/gaussian-splatting ``utils/sh_utils.py`` and the
``computeColorFromSH`` of its CUDA rasterizer, ``forward.cu``) evaluates, for a unit direction
d = (x, y, z) from the eye to the splat,

    colour = max(0.5 + Σ_k sh_k · Y_k(d), 0)      (per channel; no clamp above 1)

with the basis ordered by degree l and, within a degree, by order m = -l .. l, each function the
orthonormal real harmonic times (-1)^m (the Condon–Shortley phase kept in the real basis):
Y_1 = -C1·y, Y_2 = C1·z, Y_3 = -C1·x, and so on. The constants below are the reference's, to the
last digit; their closed forms are in the comments (``tests/test_captures.py`` checks both).
"""

import numpy as np

MAX_SH_DEGREE = 3
#: 1 / (2 √π): the degree-0 function, constant over the sphere.
SH_C0 = 0.28209479177387814
#: √3 / (2 √π): degree 1.
SH_C1 = 0.4886025119029199
#: Degree 2, signed as the reference: √15/(2√π), -√15/(2√π), √5/(4√π), -√15/(2√π), √15/(4√π).
SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792,
         0.5462742152960396)
#: Degree 3, signed as the reference: -√(35/2)/(4√π), √105/(2√π), -√(21/2)/(4√π), √7/(4√π),
#: -√(21/2)/(4√π), √105/(4√π), -√(35/2)/(4√π).
SH_C3 = (-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154,
         -0.4570457994644658, 1.445305721320277, -0.5900435899266435)
#: The constant a display colour is offset by (an all-zero capture is mid grey).
SH_COLOR_OFFSET = 0.5


def sh_coefficient_count(degree: int) -> int:
    """Coefficients per colour channel at ``degree``: (degree + 1)²."""
    if not 0 <= degree <= MAX_SH_DEGREE:
        raise ValueError(f"SH degree must be 0 to {MAX_SH_DEGREE}, not {degree}")
    return (degree + 1) ** 2


def display_to_dc(display: np.ndarray) -> np.ndarray:
    """The degree-0 coefficients whose colour is ``display`` from every direction (the inverse
    of :func:`dc_to_display`)."""
    return (np.asarray(display, np.float64) - SH_COLOR_OFFSET) / SH_C0


def dc_to_display(dc: np.ndarray) -> np.ndarray:
    """The view-independent display colour of degree-0 coefficients."""
    return SH_COLOR_OFFSET + SH_C0 * np.asarray(dc, np.float64)


def padded_sh(sh: np.ndarray, count: int) -> np.ndarray:
    """(N, K, 3) coefficients padded with zero ones (which add nothing) to ``count`` per
    channel; ``sh`` itself, not a copy, where it has them already."""
    if sh.shape[1] == count:
        return sh
    return np.pad(sh, ((0, 0), (0, count - sh.shape[1]), (0, 0)))


def sh_degree(count: int) -> int:
    """The degree whose (degree + 1)² is ``count``; a ValueError for a count that is none."""
    for degree in range(MAX_SH_DEGREE + 1):
        if (degree + 1) ** 2 == count:
            return degree
    raise ValueError(f"{count} SH coefficients per channel is no degree 0 to {MAX_SH_DEGREE} "
                     "(1, 4, 9 or 16)")


def sh_basis(directions: np.ndarray, degree: int) -> np.ndarray:
    """(M, (degree + 1)²) basis values at M unit directions, in the 3DGS order and signs."""
    sh_coefficient_count(degree)  # a ValueError past degree 3
    x, y, z = np.asarray(directions, np.float64).reshape(-1, 3).T
    columns = [np.full_like(x, SH_C0)]
    if degree >= 1:
        columns += [-SH_C1 * y, SH_C1 * z, -SH_C1 * x]
    if degree >= 2:
        xx, yy, zz = x * x, y * y, z * z
        polynomials = (x * y, y * z, 2 * zz - xx - yy, x * z, xx - yy)
        columns += [c * p for c, p in zip(SH_C2, polynomials, strict=True)]
    if degree >= 3:
        polynomials = (y * (3 * xx - yy), x * y * z, y * (4 * zz - xx - yy),
                       z * (2 * zz - 3 * xx - 3 * yy), x * (4 * zz - xx - yy), z * (xx - yy),
                       x * (xx - 3 * yy))
        columns += [c * p for c, p in zip(SH_C3, polynomials, strict=True)]
    return np.stack(columns, axis=1)


def _unit(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; a zero row becomes +z rather than a NaN."""
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.where(length > 0, vectors / np.where(length > 0, length, 1.0), (0.0, 0.0, 1.0))


def view_directions(position: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(N, 3) unit directions from the eye to each splat, the directions SH colours are
    evaluated along (in the frame of the coefficients: the world's for a capture placed by
    :func:`dofsplat.captures.transform.transform_capture`). A splat at the eye gets +z."""
    return _unit(np.asarray(position, np.float64) - np.asarray(eye, np.float64))


def sh_to_display_color(sh: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(N, 3) display (sRGB-encoded) colours of N splats' (N, K, 3) coefficients seen along
    ``directions`` ((N, 3) or one (3,), eye to splat; normalised here as the reference does):
    max(0.5 + Σ_k sh_k · Y_k, 0), no clamp above 1."""
    sh = np.asarray(sh)
    degree = sh_degree(sh.shape[1])
    d = np.broadcast_to(np.asarray(directions, np.float64), (sh.shape[0], 3))
    basis = sh_basis(_unit(d), degree)
    color = np.einsum("nk,nkc->nc", basis, sh.astype(np.float64)) + SH_COLOR_OFFSET
    return np.maximum(color, 0.0)
