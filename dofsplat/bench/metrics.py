"""Image error against a reference (DESIGN §7): PSNR, SSIM and FLIP.

PSNR is taken on the linear values the renderer produces (as everywhere in the tests). SSIM
(scikit-image) and FLIP (NVIDIA's ꟻLIP, flip-evaluator) model what a viewer sees, so they are
taken on the displayed image: RGB clamped to [0, 1] and sRGB-encoded, as written to a PNG. FLIP
assumes its default viewing condition, 67 pixels per degree.
"""

import math

import numpy as np

from dofsplat.colour import linear_to_srgb
from dofsplat.errors import DofsplatError

#: PSNR of two identical images: the MSE is floored so that the value stays finite in JSON.
PSNR_MSE_FLOOR = 1e-20
#: PSNRs at or above this are identical images (``psnr`` caps them at 200 dB); tables say so.
IDENTICAL_DB = 100.0


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB over the RGB channels, peak 1 (linear values); at most 200 dB."""
    diff = np.asarray(a, np.float64)[..., :3] - np.asarray(b, np.float64)[..., :3]
    mse = float(np.mean(diff * diff))
    return 10.0 * math.log10(1.0 / max(mse, PSNR_MSE_FLOOR))


def psnr_text(db: float, digits: int = 1, unit: str = " dB") -> str:
    """A PSNR for reports and tables: "identical" for identical images, else the value."""
    return "identical" if db >= IDENTICAL_DB else f"{db:.{digits}f}{unit}"


def displayed(image: np.ndarray) -> np.ndarray:
    """The sRGB-encoded RGB a PNG of ``image`` shows, float32 in [0, 1]."""
    return linear_to_srgb(np.clip(np.asarray(image, np.float32)[..., :3], 0.0, 1.0))


def ssim(test: np.ndarray, reference: np.ndarray) -> float:
    """Mean SSIM of the displayed images (1 = identical): scikit-image's default 7x7 uniform
    window, colour channels averaged."""
    from skimage.metrics import structural_similarity

    return float(structural_similarity(displayed(test), displayed(reference), channel_axis=2,
                                       data_range=1.0))


def flip(test: np.ndarray, reference: np.ndarray) -> float:
    """Mean LDR-ꟻLIP error of the displayed images (0 = identical, 1 = as different as can be)."""
    import flip_evaluator

    _, mean_error, _ = flip_evaluator.evaluate(displayed(reference), displayed(test), "LDR",
                                               inputsRGB=True, applyMagma=False)
    return float(mean_error)


def image_errors(test: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """All three errors of ``test`` against ``reference``."""
    return {"psnr_db": psnr(test, reference), "ssim": ssim(test, reference),
            "flip": flip(test, reference)}


def require_metrics() -> None:
    """Fail before the work, not after it, when SSIM or FLIP cannot be computed."""
    missing = [name for name, module in (("scikit-image", "skimage"),
                                         ("flip-evaluator", "flip_evaluator"))
               if not _importable(module)]
    if missing:
        raise DofsplatError(f"dofsplat bench trade scores images with {' and '.join(missing)}, "
                            "which is not installed; install it with: "
                            "pip install 'dofsplat[bench]'")


def _importable(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None
