"""Colour conventions: surfel and image colours are linear RGB in [0, 1]; files store 8-bit
colour sRGB-encoded (IEC 61966-2-1), decoded on reading (model files) and encoded on writing
(PNG images)."""

import numpy as np

#: Colour of surfels read from a file without colour (linear RGB).
DEFAULT_GREY = 0.8


#: The sRGB decode (IEC 61966-2-1): linear below the threshold (slope 1/12.92), else
#: ((c + offset) / (1 + offset))^gamma. Named once: splat.vert decodes capture colours with them.
SRGB_DECODE_THRESHOLD = 0.04045
SRGB_LINEAR_SLOPE = 12.92
SRGB_OFFSET = 0.055
SRGB_GAMMA = 2.4


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The exact sRGB EOTF (IEC 61966-2-1) on values in [0, 1] (and its curve beyond 1)."""
    c = np.asarray(encoded, np.float64)
    return np.where(c <= SRGB_DECODE_THRESHOLD, c / SRGB_LINEAR_SLOPE,
                    ((c + SRGB_OFFSET) / (1 + SRGB_OFFSET)) ** SRGB_GAMMA)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """The sRGB encoding (IEC 61966-2-1) of linear values clipped to [0, 1]."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
