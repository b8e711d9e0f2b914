"""Colour conventions: surfel and image colours are linear RGB in [0, 1]; files store 8-bit
colour sRGB-encoded (IEC 61966-2-1), decoded on reading (model files) and encoded on writing
(PNG images)."""

import numpy as np

#: Colour of surfels read from a file without colour (linear RGB).
DEFAULT_GREY = 0.8


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The exact sRGB EOTF (IEC 61966-2-1) on values in [0, 1]."""
    c = np.asarray(encoded, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """The sRGB encoding (IEC 61966-2-1) of linear values clipped to [0, 1]."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
