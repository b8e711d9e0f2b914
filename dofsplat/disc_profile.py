"""The radial profile of the disc CoC kernel (``[render] kernel = "disc"``), shared by the GL
accumulation pass (uploaded as a texture) and the NumPy twin (sampled the same way).

The lens spreads a point over a uniform disc of radius R (px); a splat's screen footprint is its
un-blurred EWA Gaussian convolved with that disc. For an isotropic Gaussian of sigma s the
normalised result at distance r is ``P(|X| <= R) / (pi R^2)`` with ``X ~ N((r, 0), s^2 I)``: the
CDF of a non-central chi-square with 2 degrees of freedom. In units of s, with ``a = r / s`` and
``b = R / s``, the setup stage scales the kernel so that a splat evaluates

    rho = amplitude * profile(a, b),   profile(a, b) = 2 P(a, b) / b^2 * T(0) / T(b)

which at b = 0 is the Gaussian's ``exp(-a^2 / 2)`` (so b = 0 is the Gaussian kernel, exactly),
and T(b) is the share of the kernel's mass inside its cutoff ``a <= b + KERNEL_CUTOFF_SIGMA``
(so every truncated kernel still integrates to the same mass as the Gaussian).

For b <= DISC_PROFILE_MAX_SIGMAS the profile is a table on a DISC_PROFILE_STEP grid in a and b,
sampled bilinearly. Beyond, the Rice distribution of |X| is close to a normal one of mean
sqrt(a^2 + 1) and the profile is ``2 Phi(b - sqrt(a^2 + 1)) / b^2 * T(0)`` (its L1 error is
0.08 % of the energy at b = 8 and falls as 1/b^3; T(b) there differs from 1 by < 1e-4).
"""

from functools import cache

import numpy as np
from scipy.special import chndtr

from dofsplat.constants import (
    DISC_PROFILE_MAX_SIGMAS,
    DISC_PROFILE_STEP,
    KERNEL_CUTOFF_SIGMA,
    KERNEL_TRUNCATED_MASS,
)

#: Samples of the table along a (0 .. DISC_PROFILE_MAX_SIGMAS + cutoff) and b (0 .. max).
PROFILE_A_SAMPLES = round((DISC_PROFILE_MAX_SIGMAS + KERNEL_CUTOFF_SIGMA) / DISC_PROFILE_STEP) + 1
PROFILE_B_SAMPLES = round(DISC_PROFILE_MAX_SIGMAS / DISC_PROFILE_STEP) + 1

#: Quadrature step (in sigmas) of the truncated mass T(b).
_MASS_STEP = 1.0 / 64.0


def _inside_probability(a: np.ndarray, b: float) -> np.ndarray:
    """P(|X| <= b), X ~ N((a, 0), I)."""
    return chndtr(b * b, 2, a * a)  # the non-central chi-square CDF (scipy.stats.ncx2.cdf)


def _truncated_mass(b: float) -> float:
    """Share of the normalised kernel's mass inside a <= b + cutoff (trapezoid rule)."""
    if b == 0.0:
        return KERNEL_TRUNCATED_MASS
    a = np.arange(0.0, b + KERNEL_CUTOFF_SIGMA + 0.5 * _MASS_STEP, _MASS_STEP)
    integrand = 2.0 * a * _inside_probability(a, b) / (b * b)
    return float(np.sum(0.5 * (integrand[1:] + integrand[:-1])) * _MASS_STEP)


@cache
def disc_profile_table() -> np.ndarray:
    """(PROFILE_B_SAMPLES, PROFILE_A_SAMPLES) float32: row j is b = j * step, column i is
    a = i * step (the texture's layout: width along a)."""
    a = np.arange(PROFILE_A_SAMPLES) * DISC_PROFILE_STEP
    rows = [np.exp(-0.5 * a * a)]
    for j in range(1, PROFILE_B_SAMPLES):
        b = j * DISC_PROFILE_STEP
        scale = 2.0 / (b * b) * KERNEL_TRUNCATED_MASS / _truncated_mass(b)
        rows.append(scale * _inside_probability(a, b))
    return np.asarray(rows, np.float32)


def normal_cdf(x: np.ndarray) -> np.ndarray:
    """Phi(x) by Abramowitz and Stegun 7.1.26 (|error| < 1.5e-7), the polynomial the shader
    uses too (GLSL has no erf)."""
    z = np.abs(x) / np.sqrt(2.0)
    t = 1.0 / (1.0 + 0.3275911 * z)
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027
                                                                          + t * 1.061405429))))
    erf = 1.0 - poly * np.exp(-z * z)
    return 0.5 * (1.0 + np.sign(x) * erf)


def _bilinear(table: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """GL's LINEAR filtering with CLAMP_TO_EDGE at texel coordinates (x, y) (texel centres at
    integers), in float64."""
    h, w = table.shape
    x = np.clip(x, 0.0, w - 1.0)
    y = np.clip(y, 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
    fx, fy = x - x0, y - y0
    t = table.astype(np.float64)
    top = t[y0, x0] * (1 - fx) + t[y0, x0 + 1] * fx
    bottom = t[y0 + 1, x0] * (1 - fx) + t[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def disc_profile(r2: np.ndarray, b: np.ndarray) -> np.ndarray:
    """profile(a, b) for a^2 = ``r2`` (the Mahalanobis radius^2 in the kernel's conic), as
    shaders/splat_fragment.glsl's kernel_profile(): the Gaussian at b = 0, the table up to
    DISC_PROFILE_MAX_SIGMAS, the normal approximation beyond."""
    r2, b = np.broadcast_arrays(np.asarray(r2, np.float64), np.asarray(b, np.float64))
    a = np.sqrt(r2)
    tabled = _bilinear(disc_profile_table(), a / DISC_PROFILE_STEP, b / DISC_PROFILE_STEP)
    safe_b = np.maximum(b, 1.0)
    approximated = (2.0 * KERNEL_TRUNCATED_MASS / (safe_b * safe_b)) * normal_cdf(
        b - np.sqrt(r2 + 1.0))
    return np.where(b <= 0.0, np.exp(-0.5 * r2),
                    np.where(b <= DISC_PROFILE_MAX_SIGMAS, tabled, approximated))
