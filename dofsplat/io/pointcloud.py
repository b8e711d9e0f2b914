"""Point clouds to surfels: PCD files through pypcd4; the shared estimation of whatever a point
set lacks (normals, radii, area weights).

PCD (``pypcd4.PointCloud.from_path``: ``DATA ascii``, ``binary`` and ``binary_compressed``):

- ``x y z`` required. Points with a NaN coordinate are dropped: that is how an organised cloud
  (``WIDTH x HEIGHT`` from a depth sensor) marks pixels without a measurement. An infinite
  coordinate is an error naming the point (row, as in the file) and field.
- colour: a packed ``rgb`` or ``rgba`` field (float or uint32 bits, 0x00RRGGBB / 0xAARRGGBB,
  unpacked by ``pypcd4.PointCloud.decode_rgb``), or separate ``r g b`` fields (integers 0–255 or
  floats 0–1). Colours are sRGB-encoded and decoded to linear. The alpha byte of a packed
  ``rgba`` is ignored (PCL writes 0 or 255 there regardless of meaning): points are opaque.
  No colour: 0.8 grey.
- ``normal_x normal_y normal_z`` when present (rows without a usable normal are estimated);
  otherwise PCA over 16 nearest neighbours, each normal turned to face the ``VIEWPOINT``
  translation (where the sensor stood), which is what makes the orientation of a scan right.
- ``radius`` when present (PCL's PointSurfel), else from the local spacing.
"""

from pathlib import Path

import numpy as np

from dofsplat.colour import DEFAULT_GREY, srgb_to_linear
from dofsplat.errors import DofsplatError, input_error
from dofsplat.surfels import Surfels
from dofsplat.surfels.area import AREA_NEIGHBOURS, area_weights
from dofsplat.surfels.estimate import knn, normals_from_neighbours, radii_from_kth_distance
from dofsplat.surfels.ply import ESTIMATE_NEIGHBOURS

try:  # the optional "io" extra
    import pypcd4
except ImportError:  # pragma: no cover - exercised only without the extra
    pypcd4 = None


def surfels_from_points(
    path: Path,
    position: np.ndarray,
    normal: np.ndarray | None,
    color: np.ndarray,
    alpha: np.ndarray | None = None,
    radius: np.ndarray | None = None,
    *,
    viewpoint: np.ndarray | None = None,
    compute_area: bool = True,
    radius_scale: float = 1.0,
    area_neighbours: int = AREA_NEIGHBOURS,
) -> Surfels:
    """Surfels from points with what is known about them; the rest is estimated from one k-NN
    query: normals where ``normal`` is None or a row is not a finite non-zero vector (oriented
    towards ``viewpoint`` when given, else consistently over the neighbour graph), radii where
    ``radius`` is None or a row is not > 0 (the spacing times ``radius_scale``), and area
    weights (``compute_area``, over ``area_neighbours`` neighbours)."""
    position = np.asarray(position, np.float64).reshape(-1, 3)
    n = len(position)
    if n == 0:
        raise input_error(path, "no valid points")
    if n < 3:
        raise input_error(path, f"only {n} valid point(s): at least 3 are needed for a surface")
    normal_bad = np.ones(n, bool)
    if normal is not None:
        normal = np.asarray(normal, np.float64).reshape(n, 3)
        length = np.linalg.norm(normal, axis=1)
        normal_bad = ~(np.isfinite(length) & (length > 0))
        normal = normal / np.where(normal_bad, 1.0, length)[:, None]
    radius_bad = np.ones(n, bool)
    if radius is not None:
        radius = np.asarray(radius, np.float64).reshape(n)
        radius_bad = ~(np.isfinite(radius) & (radius > 0))
    k = min(ESTIMATE_NEIGHBOURS, n - 1)
    dist, idx = knn(position, min(max(k, area_neighbours) + 1, n))
    if normal_bad.any():
        estimated = normals_from_neighbours(position, idx[:, : k + 1], viewpoint)
        normal = estimated if normal is None else np.where(normal_bad[:, None], estimated, normal)
    if radius_bad.any():
        estimated = radius_scale * radii_from_kth_distance(dist[:, k], k, path)
        radius = estimated if radius is None else np.where(radius_bad, estimated, radius)
    area = None
    if compute_area:
        area = area_weights(position, normal, radius, k=area_neighbours, neighbours=idx)
    return Surfels(position, normal, radius, color, alpha, area)


# --- PCD ---------------------------------------------------------------------------------------


def require_pypcd4() -> None:
    if pypcd4 is None:
        raise DofsplatError("PCD import needs pypcd4: pip install 'dofsplat[io]'")


def _load_pcd(path: Path):
    require_pypcd4()
    if not path.is_file():
        raise input_error(path, "no such file" if not path.exists() else "not a file")
    try:
        cloud = pypcd4.PointCloud.from_path(path)
        data = cloud.pc_data
    except Exception as err:  # pypcd4 raises ValueError, pydantic errors, lzf errors, ...
        raise input_error(path, f"not a readable PCD file ({_cause(err)})") from err
    return cloud, data


def _cause(err: Exception) -> str:
    """One short line for what pypcd4 raised; its header validation (pydantic) lists the
    header entries that are missing or invalid."""
    errors = getattr(err, "errors", None)
    if callable(errors):
        try:
            keys = sorted({str(e["loc"][0]).upper() for e in errors() if e.get("loc")})
            return "header entries missing or invalid: " + " ".join(keys)
        except Exception:
            pass
    text = " ".join(str(err).split()) or type(err).__name__
    return f"{type(err).__name__}: {text[:200]}"


def _field(path: Path, data: np.ndarray, name: str) -> np.ndarray | None:
    if data.dtype.names is None or name not in data.dtype.names:
        return None
    col = data[name]
    if col.ndim != 1:
        raise input_error(path, "must have COUNT 1", field=name)
    return col


def _pcd_colour(path: Path, data: np.ndarray, rows: np.ndarray) -> np.ndarray:
    n = len(rows)
    for name in ("rgb", "rgba"):
        packed = _field(path, data, name)
        if packed is not None:
            if packed.dtype.itemsize != 4:
                raise input_error(path, "a packed colour must be 4 bytes (SIZE 4)", field=name)
            rgb = pypcd4.PointCloud.decode_rgb(np.ascontiguousarray(packed[rows]))
            return srgb_to_linear(rgb / 255.0).astype(np.float32)
    channels = [_field(path, data, c) for c in "rgb"]
    if all(c is None for c in channels):
        return np.full((n, 3), DEFAULT_GREY, np.float32)
    if any(c is None for c in channels):
        missing = "rgb"[[c is None for c in channels].index(True)]
        raise input_error(path, "missing (the file has some of r g b)", field=missing)
    out = []
    for name, col in zip("rgb", channels, strict=True):
        values = col[rows].astype(np.float64)
        top = 255.0 if col.dtype.kind in "iu" else 1.0
        bad = np.flatnonzero(~((values >= 0) & (values <= top)))
        if len(bad):
            raise input_error(path, f"colour outside 0–{top:g} (or NaN)", row=int(rows[bad[0]]),
                              field=name)
        out.append(values / top)
    return srgb_to_linear(np.stack(out, axis=1)).astype(np.float32)


def read_pcd(path: str | Path, *, compute_area: bool = True) -> Surfels:
    """Surfels from a PCD point cloud (see the module docstring)."""
    path = Path(path)
    cloud, data = _load_pcd(path)
    coords = [_field(path, data, a) for a in "xyz"]
    for axis, col in zip("xyz", coords, strict=True):
        if col is None:
            raise input_error(path, "missing: a PCD point cloud needs x y z", field=axis)
        if col.dtype.kind not in "iuf":
            raise input_error(path, "must be numeric", field=axis)
    xyz = np.stack([c.astype(np.float64) for c in coords], axis=1)
    rows = np.flatnonzero(~np.isnan(xyz).any(axis=1))  # organised clouds: NaN = no measurement
    xyz = xyz[rows]
    inf = np.argwhere(~np.isfinite(xyz))
    if len(inf):
        row, axis = inf[0]
        raise input_error(path, "infinite coordinate", row=int(rows[row]), field="xyz"[axis])
    color = _pcd_colour(path, data, rows)
    normal = None
    normal_cols = [_field(path, data, f"normal_{a}") for a in "xyz"]
    if all(c is not None for c in normal_cols):
        normal = np.stack([c[rows].astype(np.float64) for c in normal_cols], axis=1)
    radius_col = _field(path, data, "radius")
    radius = None if radius_col is None else radius_col[rows].astype(np.float64)
    viewpoint = np.asarray(cloud.metadata.viewpoint[:3], np.float64)
    if not np.all(np.isfinite(viewpoint)):
        viewpoint = None
    return surfels_from_points(path, xyz, normal, color, None, radius, viewpoint=viewpoint,
                               compute_area=compute_area)



# --- Expe point sets (.pts) ----------------------------------------------------------------------

#: The header line of Gael Guennebaud's Expe binary point sets (no library reads them).
EXPE_MAGIC = "[Expe/PointSet/Binary/0.1]"
#: Properties whose meaning we know, by name and byte size; others are skipped by their size.
_EXPE_KNOWN = {"position": ("3f4", 12), "radius": ("f4", 4), "normal": ("3f4", 12),
               "color": ("4u1", 4)}


def read_expe_pts(path: str | Path, *, compute_area: bool = True) -> Surfels:
    """Surfels from an Expe binary point set: an ASCII header (``property NAME BYTES`` lines,
    ``nofpoints N``, ``data``) followed by N packed little-endian records. ``position`` is
    required; ``normal``, ``radius`` (used where > 0) and ``color`` (sRGB bytes; the fourth byte
    is not an alpha in the files seen, so it is ignored) are used when present; what is missing
    is estimated."""
    path = Path(path)
    raw = path.read_bytes()
    end = raw.find(b"\ndata\n")
    if not raw.startswith(EXPE_MAGIC.encode()) or end < 0:
        raise input_error(path, f"not an Expe point set (expected '{EXPE_MAGIC}' ... 'data')")
    fields, count = [], None
    for line_no, line in enumerate(raw[:end].decode("ascii", "replace").splitlines()[1:], 2):
        words = line.split()
        if len(words) == 3 and words[0] == "property" and words[2].isdigit():
            name, size = words[1], int(words[2])
            known = _EXPE_KNOWN.get(name)
            if known is not None and known[1] != size:
                raise input_error(path, f"header line {line_no}: '{name}' has {size} bytes, "
                                  f"expected {known[1]}", field=name)
            fields.append((name, known[0] if known else f"V{size}"))
        elif len(words) == 2 and words[0] == "nofpoints" and words[1].isdigit():
            count = int(words[1])
        elif words:
            raise input_error(path, f"header line {line_no}: cannot read '{line.strip()}'")
    names = [name for name, _ in fields]
    if count is None or "position" not in names:
        raise input_error(path, "the header needs 'nofpoints' and a 'position' property")
    record = np.dtype([(n, "<" + t if t[0] not in "V" else t) for n, t in fields])
    body = raw[end + len(b"\ndata\n"):]
    if len(body) < count * record.itemsize:
        raise input_error(path, f"truncated: {count} records of {record.itemsize} bytes need "
                          f"{count * record.itemsize} bytes, the file has {len(body)}")
    data = np.frombuffer(body, record, count)
    position = data["position"].astype(np.float64)
    bad = np.argwhere(~np.isfinite(position))
    if len(bad):
        raise input_error(path, "non-finite coordinate", row=int(bad[0][0]), field="position")
    normal = data["normal"].astype(np.float64) if "normal" in names else None
    radius = data["radius"].astype(np.float64) if "radius" in names else None
    if "color" in names:
        color = srgb_to_linear(data["color"][:, :3] / 255.0).astype(np.float32)
    else:
        color = np.full((count, 3), DEFAULT_GREY, np.float32)
    return surfels_from_points(path, position, normal, color, None, radius,
                               compute_area=compute_area)
