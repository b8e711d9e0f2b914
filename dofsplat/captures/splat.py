"""antimatter15/splat ``.splat`` files: headerless 32-byte little-endian records, one a splat.

The record (antimatter15/splat ``main.js`` reads it, its ``convert.py`` writes it from a 3DGS
PLY)::

    bytes  0-11  x y z            float32
    bytes 12-23  scale 0 1 2      float32, linear standard deviations (exp of the 3DGS logs)
    bytes 24-27  R G B A          uint8: the degree-0 display colour 0.5 + C0·f_dc and the
                                  opacity sigmoid(logit), times 255
    bytes 28-31  rotation         uint8: (q + 1)·128 per component, w x y z (w first)

A capture read from it has degree-0 colours (sh = (RGB/255 − 0.5) / C0) and its kind is "splat".
Writing keeps only the degree-0 (view-independent) colour: the format has no room for more.
"""

from pathlib import Path

import numpy as np

from dofsplat.captures import Capture
from dofsplat.captures.checks import CaptureRows
from dofsplat.captures.sh import dc_to_display, display_to_dc
from dofsplat.errors import input_error

SPLAT_SUFFIX = ".splat"
SPLAT_RECORD = np.dtype([("position", "<f4", (3,)), ("scale", "<f4", (3,)),
                         ("color", "u1", (4,)), ("rotation", "u1", (4,))])
SPLAT_RECORD_BYTES = 32
assert SPLAT_RECORD.itemsize == SPLAT_RECORD_BYTES
#: A quaternion component q is stored as the byte q·128 + 128 (clipped to 0..255).
QUATERNION_STEP = 1 / 128
#: Colour and opacity bytes are v·255.
COLOR_STEP = 1 / 255


def read_splat(path: Path) -> Capture:
    """A capture from a ``.splat`` file (record layout in the module docstring).

    One-line DofsplatErrors name the file (and the first bad record as its row, with the field)
    for an empty file, a size that is no whole number of records (truncated), a NaN/Inf
    position or scale, a negative or overflowing scale and an all-128 (zero) quaternion."""
    size = path.stat().st_size
    if size == 0:
        raise input_error(path, "empty file: no splats")
    if size % SPLAT_RECORD_BYTES:
        rows = size // SPLAT_RECORD_BYTES
        raise input_error(path, f"truncated: {size} bytes is no whole number of "
                          f"{SPLAT_RECORD_BYTES}-byte records (the last has "
                          f"{size % SPLAT_RECORD_BYTES} bytes)", row=rows)
    try:
        records = np.fromfile(path, dtype=SPLAT_RECORD)
    except OSError as err:
        raise input_error(path, f"cannot read ({err.strerror or err})") from err
    bad = CaptureRows(path)
    position = np.stack([bad.finite(name, records["position"][:, axis])
                         for axis, name in enumerate("xyz")], axis=1)
    scale = bad.linear_scale(["scale_0", "scale_1", "scale_2"], records["scale"])
    rotation = bad.unit_quaternion(
        "rotation", (records["rotation"].astype(np.float64) - 128) * QUATERNION_STEP)
    bad.raise_if_any()
    rgba = records["color"].astype(np.float64) * COLOR_STEP
    sh = display_to_dc(rgba[:, :3])[:, None, :]
    return Capture(position, scale, rotation, rgba[:, 3], sh, "splat")


def _to_bytes(unit_values: np.ndarray, step: float) -> np.ndarray:
    """Values on [0, 255·step] as the nearest byte (rounding, not the truncation of
    antimatter15's convert.py, so a read-then-written file keeps its bytes)."""
    return np.clip(np.rint(unit_values / step), 0, 255).astype(np.uint8)


def splat_records(capture: Capture) -> np.ndarray:
    """``capture`` as ``.splat`` records: positions and scales in float32, the degree-0 display
    colour and the opacity in 1/255 steps, the quaternion in 1/128 steps."""
    records = np.empty(len(capture), dtype=SPLAT_RECORD)
    with np.errstate(over="ignore"):  # what float32 cannot hold is refused by the caller
        records["position"] = capture.position
        records["scale"] = capture.scale
    color = dc_to_display(capture.sh[:, 0, :])
    records["color"][:, :3] = _to_bytes(color, COLOR_STEP)
    records["color"][:, 3] = _to_bytes(capture.opacity, COLOR_STEP)
    records["rotation"] = _to_bytes(capture.rotation + 1, QUATERNION_STEP)
    return records
