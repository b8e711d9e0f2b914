"""Surfel PLY files (DESIGN §2): read with validation, write atomically. Parsing is ``plyfile``'s.

Vertex properties read:

- ``x y z`` (required, any numeric type);
- ``nx ny nz`` (optional; normalised to unit length; estimated by PCA over the k nearest
  neighbours, consistently oriented, when absent);
- ``red green blue`` (optional): integer types are sRGB-encoded 0–255 and decoded to linear with
  the exact sRGB EOTF; float types are linear 0–1. Absent: 0.8 grey;
- ``alpha`` (optional): integer /255 or float 0–1, linear, no sRGB decoding. Absent: opaque;
- ``radius`` (optional; estimated from the k-NN spacing when absent). **A radius of 0 is
  replaced by the estimated radius of that surfel** (a zero-width disc would render nothing);
- ``area`` (optional): area weights as written by ``write_surfel_ply``; when absent they are
  computed with ``area_weights`` (unless ``compute_area=False``).

A bad row never renders silently: the first one (0-based vertex index) gets a one-line
``DofsplatError`` naming the file, the row and the field.
"""

import os
import struct
from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement, PlyElementParseError, PlyParseError

from dofsplat.atomic import atomic_output
from dofsplat.colour import DEFAULT_GREY, srgb_to_linear
from dofsplat.errors import FirstBadRow, input_error
from dofsplat.surfels import Surfels
from dofsplat.surfels.area import AREA_NEIGHBOURS, area_weights
from dofsplat.surfels.estimate import (
    estimate_normals,
    estimate_radii,
    knn,
    normals_from_neighbours,
    radii_from_kth_distance,
)

#: Neighbours used by the estimators (besides the point itself) when a file lacks normals/radii.
ESTIMATE_NEIGHBOURS = 16
#: Elements that make a PLY file a mesh rather than a point set (dofsplat.io reads those).
MESH_ELEMENTS = ("face", "tristrips")
#: How far detection reads for ``end_header`` (a 3DGS header is about 1.5 KB).
HEADER_LIMIT = 1 << 20
#: What plyfile and the OS raise on unreadable, truncated or malformed files.
_READ_ERRORS = (
    PlyParseError,
    struct.error,
    ValueError,
    IndexError,
    EOFError,
    OSError,
    UnicodeDecodeError,
    TypeError,
    KeyError,
    MemoryError,
)


# --- reading ---------------------------------------------------------------------------------


def read_ply(path: Path) -> PlyData:
    """Parse a PLY file (any elements), turning every way it can fail into one DofsplatError."""
    if not path.exists():
        raise input_error(path, "no such file")
    if path.is_dir():
        raise input_error(path, "is a directory, not a PLY file")
    try:
        # Memory-mapped (copy-on-write): plyfile's non-mmap binary reader loops over rows in
        # Python (13 s per million vertices). It still checks the file size up front, so a
        # truncated file fails here; the columns are copied out before the map is dropped.
        return PlyData.read(str(path), mmap="c")
    except PlyElementParseError as err:  # a bad value or a file cut short: its row and field
        field = err.prop.name if err.prop is not None else None
        raise input_error(path, "not a readable PLY file: truncated or malformed data "
                          f"({err.message})", row=err.row, field=field) from err
    except _READ_ERRORS as err:
        cause = str(err) or type(err).__name__
        raise input_error(path, f"not a readable PLY file ({type(err).__name__}: {cause})") from err


def read_ply_header(path: Path) -> dict[str, list[str]] | None:
    """Element name -> property names from a PLY header, or None for a file that is not one.
    Reads the header only: what kind of model a file holds (mesh, surfels, capture) is decided
    without parsing its rows."""
    try:
        with open(path, "rb") as f:
            if f.readline(16).rstrip(b"\r\n") != b"ply":
                return None
            elements: dict[str, list[str]] = {}
            properties: list[str] | None = None
            while f.tell() < HEADER_LIMIT:
                line = f.readline(4096)
                if not line:
                    return None
                words = line.decode("ascii", "replace").split()
                if not words:
                    continue
                if words[0] == "end_header":
                    return elements
                if words[0] == "element" and len(words) >= 2:
                    properties = elements.setdefault(words[1], [])
                elif words[0] == "property" and properties is not None and len(words) >= 3:
                    properties.append(words[-1])
    except OSError:
        return None
    return None


def _vertex_data(path: Path, ply: PlyData) -> np.ndarray:
    names = [el.name for el in ply.elements]
    for mesh in MESH_ELEMENTS:
        if mesh in names:
            raise input_error(
                path,
                f"has a '{mesh}' element: it is a mesh, and mesh import is not available in this "
                "version; give a point set (a 'vertex' element only)",
            )
    if "vertex" not in names:
        raise input_error(path, "no 'vertex' element: not a surfel file", field="vertex")
    return ply["vertex"].data


def _column(path: Path, data: np.ndarray, name: str) -> np.ndarray | None:
    """A scalar numeric property as an array (its own dtype), or None when absent."""
    if data.dtype.names is None or name not in data.dtype.names:
        return None
    col = data[name]
    if col.dtype.kind not in "biuf":
        raise input_error(path, "must be a scalar numeric property, not a list", field=name)
    return col


def _group(path: Path, data: np.ndarray, names: tuple[str, ...]) -> list[np.ndarray] | None:
    """All properties of a group (e.g. nx ny nz), None if none; a partial group is an error."""
    cols = [_column(path, data, name) for name in names]
    present = [c is not None for c in cols]
    if not any(present):
        return None
    if not all(present):
        missing = names[present.index(False)]
        raise input_error(path, f"missing (the file has some of {' '.join(names)})", field=missing)
    return cols


def _unit_interval(bad: FirstBadRow, name: str, col: np.ndarray) -> np.ndarray:
    """A colour/alpha channel as linear-ready values in [0, 1] (integers scaled by 1/255)."""
    if col.dtype.kind in "biu":
        values = col.astype(np.float64)
        bad.check((values < 0) | (values > 255), name, "integer value outside 0–255")
        return values / 255.0
    values = col.astype(np.float64)
    bad.check(~((values >= 0) & (values <= 1)), name, "float value outside [0, 1] (or NaN)")
    return values


def _read_colour(bad: FirstBadRow, cols: list[np.ndarray] | None, n: int) -> np.ndarray:
    if cols is None:
        return np.full((n, 3), DEFAULT_GREY, np.float32)
    channels = []
    for name, col in zip(("red", "green", "blue"), cols, strict=True):
        values = _unit_interval(bad, name, col)
        channels.append(srgb_to_linear(values) if col.dtype.kind in "biu" else values)
    return np.stack(channels, axis=1)


def _read_normals(bad: FirstBadRow, cols: list[np.ndarray] | None) -> np.ndarray | None:
    if cols is None:
        return None
    normal = np.stack(
        [bad.finite(name, c) for name, c in zip(("nx", "ny", "nz"), cols, strict=True)], 1
    )
    # hypot avoids the underflow of squaring tiny but valid components.
    length = np.hypot(np.hypot(normal[:, 0], normal[:, 1]), normal[:, 2])
    degenerate = ~(np.isfinite(length) & (length > 0))
    bad.check(degenerate, "nx ny nz", "zero-length or non-finite normal")
    return normal / np.where(degenerate, 1.0, length)[:, None]


def _read_nonnegative(bad: FirstBadRow, name: str, col: np.ndarray | None) -> np.ndarray | None:
    if col is None:
        return None
    values = bad.finite(name, col)
    bad.check(values < 0, name, "negative")
    return values


def _estimate_missing(
    path: Path, position: np.ndarray, normal: np.ndarray | None, radius: np.ndarray | None,
    area_needed: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Fill in normals, radii (and their zero entries) from one shared k-NN query (warnings
    name ``path``).

    Returns the normals, the radii and the neighbour lists (for ``area_weights``; None when no
    query was needed).
    """
    n = len(position)
    need_radius = radius is None or bool(np.any(radius == 0))
    if normal is not None and not need_radius and not area_needed:
        return normal, radius, None
    if n <= 2:  # too few points for a plane or a density: the estimators' documented defaults
        normal = estimate_normals(position) if normal is None else normal
        est = estimate_radii(position, source=path)
        radius = est if radius is None else np.where(radius == 0, est, radius)
        return normal, radius, None
    k = min(ESTIMATE_NEIGHBOURS, n - 1)
    dist, idx = knn(position, min(n, max(k + 1, AREA_NEIGHBOURS)))
    if normal is None:
        normal = normals_from_neighbours(position, idx[:, : k + 1])
    if need_radius:
        est = radii_from_kth_distance(dist[:, k], k, path)
        radius = est if radius is None else np.where(radius == 0, est, radius)
    return normal, radius, idx


def read_surfel_ply(path: str | os.PathLike, *, compute_area: bool = True) -> Surfels:
    """Read a surfel PLY file (see the module docstring for the properties and repairs).

    Raises a one-line ``DofsplatError`` naming the file (and, for bad values, the first bad row
    and its field) for a missing, unreadable, truncated or malformed file, a mesh, a missing
    ``vertex`` element or x/y/z property, NaN/Inf, zero-length normals, negative radii and
    colours or alpha out of range. An empty vertex element gives empty ``Surfels``.
    """
    path = Path(path)
    data = _vertex_data(path, read_ply(path))
    xyz = _group(path, data, ("x", "y", "z"))
    if xyz is None:
        raise input_error(path, "missing: surfel positions are required", field="x")
    n = len(data)
    bad = FirstBadRow(path)
    position = np.stack([bad.finite(name, c) for name, c in zip("xyz", xyz, strict=True)], axis=1)
    normal = _read_normals(bad, _group(path, data, ("nx", "ny", "nz")))
    color = _read_colour(bad, _group(path, data, ("red", "green", "blue")), n)
    alpha_col = _column(path, data, "alpha")
    alpha = None if alpha_col is None else _unit_interval(bad, "alpha", alpha_col)
    radius = _read_nonnegative(bad, "radius", _column(path, data, "radius"))
    area = _read_nonnegative(bad, "area", _column(path, data, "area"))
    bad.raise_if_any()

    area_needed = compute_area and area is None
    normal, radius, neighbours = _estimate_missing(path, position, normal, radius,
                                                   area_needed)
    if area_needed:
        area = area_weights(position, normal, radius, neighbours=neighbours)
    return Surfels(position, normal, radius, color, alpha, area)


# --- writing ---------------------------------------------------------------------------------


def _vertex_array(surfels: Surfels) -> np.ndarray:
    """x y z as double (precision far from the origin), everything else as float32."""
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    fields += [(name, "<f4") for name in ("nx", "ny", "nz", "red", "green", "blue", "alpha")]
    fields += [("radius", "<f4")]
    if surfels.area is not None:
        fields += [("area", "<f4")]
    out = np.empty(len(surfels), dtype=fields)
    for axis, name in enumerate("xyz"):
        out[name] = surfels.position[:, axis]
        out["n" + name] = surfels.normal[:, axis]
    for channel, name in enumerate(("red", "green", "blue")):
        out[name] = surfels.color[:, channel]
    out["alpha"] = surfels.alpha
    out["radius"] = surfels.radius
    if surfels.area is not None:
        out["area"] = surfels.area
    return out


def write_surfel_ply(path: str | os.PathLike, surfels: Surfels, *, binary: bool = True) -> None:
    """Write ``surfels`` to a PLY file (binary little-endian, or ASCII) that ``read_surfel_ply``
    reads back unchanged: colours as linear floats 0–1, alpha, radius and, when computed, area.

    Atomic: the data go to a temporary file in the same folder, renamed over ``path`` only once
    complete, so a crash or a full disk never leaves a half-written file under the final name.
    """
    path = Path(path)
    element = PlyElement.describe(_vertex_array(surfels), "vertex")
    ply = PlyData([element], text=not binary, byte_order="<", comments=["written by dofsplat"])
    with atomic_output(path) as tmp, tmp.open("wb") as stream:
        ply.write(stream)
