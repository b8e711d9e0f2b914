"""Writing images: PNG as sRGB-encoded 8-bit RGB, EXR as linear float RGBA (OpenImageIO).

Writes are atomic: the image goes to a temporary file beside the target, which is renamed over
it only once complete, so an interrupted or failed write never leaves a half-written file.
"""

import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from dofsplat.atomic import atomic_output
from dofsplat.colour import linear_to_srgb, srgb_to_linear
from dofsplat.errors import DofsplatError
from dofsplat.output_paths import check_writable

IMAGE_EXTENSIONS = (".png", ".exr")


def check_output_path(path: str | os.PathLike) -> Path:
    """Validate an output path before any work is done: a known extension, a folder that takes
    a new file (``dofsplat.output_paths.check_writable``)."""
    path = _image_path(path)
    check_writable(path)
    return path


def _image_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() not in IMAGE_EXTENSIONS:
        known = " or ".join(IMAGE_EXTENSIONS)
        raise DofsplatError(f"{path}: unsupported image extension '{path.suffix}' (use {known})")
    return path


def write_image(path: str | os.PathLike, rgba: np.ndarray) -> Path:
    """Write an (H, W, 4) linear float image (rows top to bottom) atomically."""
    path = check_output_path(path)
    rgba = np.nan_to_num(np.asarray(rgba, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if path.suffix.lower() == ".png":
        pixels = np.round(linear_to_srgb(rgba[..., :3]) * 255.0).astype(np.uint8)
    else:
        pixels = np.ascontiguousarray(rgba)
    # OpenImageIO picks the format by the file's extension: the temporary name keeps it.
    with atomic_output(path, suffix=path.suffix, what="image") as tmp:
        buf = oiio.ImageBuf(pixels)
        if not buf.write(str(tmp)):
            raise DofsplatError(f"{path}: cannot write image: {buf.geterror() or oiio.geterror()}")
    return path


def read_image(path: str | os.PathLike) -> np.ndarray:
    """An image as float32 (H, W, C): PNG values decoded to linear, EXR as stored."""
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise DofsplatError(f"{path}: cannot read image: {buf.geterror()}")
    pixels = buf.get_pixels(oiio.FLOAT)
    if Path(path).suffix.lower() == ".png":
        pixels = srgb_to_linear(pixels)
    return pixels.astype(np.float32)
