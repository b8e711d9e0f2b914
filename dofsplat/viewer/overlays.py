"""What the viewer draws over (or instead of) the image, in NumPy on linear RGB: the CoC map
(signed false colour), focus peaking (the pixels whose CoC is under a threshold, outlined), the
comparison's split screen and its difference heat map. Each is a pure function of arrays, so
the tests check the window's pixels against the same arrays computed on their own."""

import numpy as np

#: The overlays, in the order the O key steps through them.
OVERLAYS = ("none", "coc", "peaking")
#: The comparison's two views: the split screen and the heat map (the H key toggles them).
COMPARISONS = ("split", "heat")
#: CoC map colours (linear RGB): in front of the focus plane, behind it, at it, no surface.
FRONT_COLOUR = np.array([1.0, 0.25, 0.02])
BEHIND_COLOUR = np.array([0.02, 0.3, 1.0])
FOCUS_COLOUR = np.array([1.0, 1.0, 1.0])
EMPTY_COLOUR = np.array([0.18, 0.18, 0.18])
#: Focus peaking: the outline's colour, and how much the sharp region is tinted with it.
PEAKING_COLOUR = np.array([0.1, 1.0, 0.1])
PEAKING_TINT = 0.25
#: The line between the split screen's halves.
SPLIT_LINE_COLOUR = np.array([1.0, 1.0, 1.0])
#: Heat map ramp (linear RGB) from no difference to ``heat_scale`` and above.
HEAT_RAMP = np.array([[0.0, 0.0, 0.0], [0.6, 0.0, 0.05], [1.0, 0.45, 0.0], [1.0, 1.0, 0.6]])


def coc_colours(signed_coc: np.ndarray, scale_px: float) -> np.ndarray:
    """(H, W, 3) false colour of a signed CoC map: white at the focus plane, towards orange in
    front of it and blue behind, saturating at ``scale_px``; grey where there is no surface."""
    c = np.asarray(signed_coc, np.float64)
    empty = np.isnan(c)
    t = np.clip(np.nan_to_num(c) / scale_px, -1.0, 1.0)[..., None]
    side = np.where(t >= 0.0, FRONT_COLOUR, BEHIND_COLOUR)
    rgb = FOCUS_COLOUR * (1.0 - np.abs(t)) + side * np.abs(t)
    rgb[empty] = EMPTY_COLOUR
    return rgb


def in_focus(signed_coc: np.ndarray, threshold_px: float) -> np.ndarray:
    """Pixels with a surface whose CoC radius is under ``threshold_px``."""
    c = np.asarray(signed_coc, np.float64)
    with np.errstate(invalid="ignore"):
        return np.abs(c) < threshold_px  # NaN compares False: no surface, not in focus


def outline(mask: np.ndarray) -> np.ndarray:
    """The pixels of ``mask`` with a 4-neighbour outside it (the image's border counts as
    outside)."""
    padded = np.pad(mask, 1, constant_values=False)
    interior = (padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:])
    return mask & ~interior


def peaking(rgb: np.ndarray, signed_coc: np.ndarray, threshold_px: float) -> np.ndarray:
    """``rgb`` (H, W, 3) with the sharp region (CoC under ``threshold_px``) tinted and its
    outline drawn in the peaking colour."""
    sharp = in_focus(signed_coc, threshold_px)
    out = np.array(rgb[..., :3], np.float64)
    out[sharp] = (1.0 - PEAKING_TINT) * out[sharp] + PEAKING_TINT * PEAKING_COLOUR
    out[outline(sharp)] = PEAKING_COLOUR
    return out


def difference(fast: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(H, W) mean absolute RGB difference of two linear images."""
    return np.abs(np.asarray(fast, np.float64)[..., :3]
                  - np.asarray(truth, np.float64)[..., :3]).mean(axis=2)


def heat_colours(diff: np.ndarray, heat_scale: float) -> np.ndarray:
    """(H, W, 3) heat map of a difference image, black (none) to pale yellow (``heat_scale``
    and above), through the ramp :data:`HEAT_RAMP`."""
    t = np.clip(np.asarray(diff, np.float64) / heat_scale, 0.0, 1.0) * (len(HEAT_RAMP) - 1)
    i = np.minimum(t.astype(np.int64), len(HEAT_RAMP) - 2)
    f = (t - i)[..., None]
    return HEAT_RAMP[i] * (1.0 - f) + HEAT_RAMP[i + 1] * f


def split(left: np.ndarray, right: np.ndarray, column: int) -> np.ndarray:
    """``left`` (H, W, 3) up to ``column``, ``right`` after it, and a line between them."""
    out = np.array(right, np.float64)
    out[:, :column] = left[:, :column]
    out[:, column] = SPLIT_LINE_COLOUR
    return out


def upscaled(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` (h, w, C) scaled to ``size`` (W, H) by the nearest texel, as the display draws
    a reduced-resolution interaction frame."""
    rows = np.arange(size[1]) * image.shape[0] // size[1]
    cols = np.arange(size[0]) * image.shape[1] // size[0]
    return image[rows][:, cols]


def with_alpha(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 4) float32 with alpha 1, the display's format."""
    return np.concatenate([rgb, np.ones((*rgb.shape[:2], 1))], axis=2).astype(np.float32)
