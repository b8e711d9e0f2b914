"""Capture files by extension: :func:`read_capture` for ``.ply`` (3DGS, 2DGS) and ``.splat``,
:func:`write_capture` writing any of the three formats atomically, and :func:`is_capture_ply`
for the model dispatcher (``dofsplat.io``)."""

import os
from pathlib import Path

import numpy as np

from dofsplat.atomic import atomic_output
from dofsplat.captures import Capture
from dofsplat.captures.ply import PLY_LAYOUTS, is_capture_ply, ply_data, read_capture_ply
from dofsplat.captures.splat import SPLAT_SUFFIX, read_splat, splat_records
from dofsplat.errors import DofsplatError, input_error

PLY_SUFFIX = ".ply"
CAPTURE_SUFFIXES = (PLY_SUFFIX, SPLAT_SUFFIX)
#: ``write_capture`` formats and the extension each must have.
CAPTURE_FORMATS = {"3dgs": PLY_SUFFIX, "2dgs": PLY_SUFFIX, "splat": SPLAT_SUFFIX}


def read_capture(path: str | os.PathLike) -> Capture:
    """A capture from a 3DGS or 2DGS PLY (told apart by the header) or a ``.splat`` file.
    Every bad input is a one-line DofsplatError naming the file (and row and field where a
    value is at fault); no input is ever executed (plyfile and NumPy parse the data)."""
    path = Path(path)
    if not path.exists():
        raise input_error(path, "no such file")
    if not path.is_file():
        raise input_error(path, "not a file")
    suffix = path.suffix.lower()
    if suffix not in CAPTURE_SUFFIXES:
        raise input_error(path, f"unknown capture file extension '{path.suffix}' "
                          f"(known: {' '.join(CAPTURE_SUFFIXES)})")
    return read_splat(path) if suffix == SPLAT_SUFFIX else read_capture_ply(path)


def _check_float32(path: Path, records: np.ndarray) -> None:
    """Refuse to write a value float32 cannot hold (it would read back as Inf)."""
    for name in records.dtype.names:
        column = records[name]
        if column.dtype.kind != "f":
            continue
        bad = ~np.isfinite(column.reshape(len(column), -1)).all(axis=1)
        if bad.any():
            raise DofsplatError(f"{path}: cannot write row {int(np.argmax(bad))}, field "
                                f"'{name}': not finite in float32 (NaN, Inf or too large)")


def write_capture(path: str | os.PathLike, capture: Capture, format: str | None = None) -> Path:
    """Write ``capture`` as "3dgs" or "2dgs" (PLY) or "splat", atomically; :func:`read_capture`
    reads it back within float32 rounding (``.splat``: within its 1/255 colour and opacity and
    1/128 quaternion steps, degree-0 colour only). ``format`` defaults to "splat" for a
    ``.splat`` path, else the capture's own layout ("3dgs" for a "splat" capture)."""
    path = Path(path)
    if format is None:
        if path.suffix.lower() == SPLAT_SUFFIX:
            format = "splat"
        else:
            format = capture.kind if capture.kind in PLY_LAYOUTS else "3dgs"
    if format not in CAPTURE_FORMATS:
        raise DofsplatError(f"{path}: unknown capture format '{format}' "
                            f"(known: {' '.join(CAPTURE_FORMATS)})")
    if path.suffix.lower() != CAPTURE_FORMATS[format]:
        raise DofsplatError(f"{path}: a '{format}' capture is written to a "
                            f"{CAPTURE_FORMATS[format]} file, not '{path.suffix}'")
    if format == "splat":
        records = splat_records(capture)
        _check_float32(path, records)
        with atomic_output(path) as tmp:
            tmp.write_bytes(records.tobytes())
    else:
        ply = ply_data(path, capture, format)
        _check_float32(path, ply["vertex"].data)
        with atomic_output(path) as tmp, tmp.open("wb") as stream:
            ply.write(stream)
    return path


__all__ = ["CAPTURE_FORMATS", "CAPTURE_SUFFIXES", "is_capture_ply", "read_capture",
           "write_capture"]
