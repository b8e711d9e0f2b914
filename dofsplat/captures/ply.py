"""Capture PLY files: the 3DGS layout and its 2DGS variant, read with validation (plyfile,
memory-mapped) and turned into PLY data for writing.

The layout (graphdeco-inria/gaussian-splatting ``GaussianModel.save_ply``; 2DGS,
hbb1/2d-gaussian-splatting, writes the same with two scales), one ``vertex`` element of float32
properties in this order::

    x y z  nx ny nz  f_dc_0 f_dc_1 f_dc_2  f_rest_0 .. f_rest_{3(K-1)-1}  opacity
    scale_0 scale_1 [scale_2]  rot_0 rot_1 rot_2 rot_3

- ``nx ny nz``: written as zeros by the reference; ignored on reading (and optional);
- ``f_dc_*``: the degree-0 coefficient of R, G, B; ``f_rest_*`` the others **channel-major**:
  all K-1 of red, then of green, then of blue (K = 16 at degree 3: f_rest_0..44);
- ``opacity``: a logit (opacity = sigmoid); ``scale_*``: natural logs of the standard
  deviations; ``rot_*``: a quaternion w x y z, not necessarily of unit length (normalised here).

Any numeric property type is read; other properties (Mip-Splatting's ``filter_3D``, ...) are
ignored. Only the properties read are checked (NaN/Inf, overflowing log-scales, zero
quaternions), each bad value reported as the first bad row with its field.
"""

from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement
from scipy.special import logit

from dofsplat.captures import Capture
from dofsplat.captures.checks import CaptureRows
from dofsplat.errors import DofsplatError, input_error
from dofsplat.surfels.ply import MESH_ELEMENTS, read_ply, read_ply_header

POSITION_FIELDS = ("x", "y", "z")
#: Written as zeros, as the reference writes them: 3DGS has no normals.
NORMAL_FIELDS = ("nx", "ny", "nz")
DC_FIELDS = ("f_dc_0", "f_dc_1", "f_dc_2")
REST_PREFIX = "f_rest_"
OPACITY_FIELD = "opacity"
ROTATION_FIELDS = ("rot_0", "rot_1", "rot_2", "rot_3")
SCALE_FIELDS = {"3dgs": ("scale_0", "scale_1", "scale_2"), "2dgs": ("scale_0", "scale_1")}
PLY_LAYOUTS = tuple(SCALE_FIELDS)
#: Vertex properties that only a capture has (any one makes a PLY a capture for the dispatcher;
#: ``packed_position`` marks the PlayCanvas/SuperSplat compressed layout, refused with a note).
CAPTURE_MARKERS = frozenset({"f_dc_0", "opacity", "scale_0", "rot_0", "packed_position"})
#: Opacities written as logits are kept this far inside (0, 1): logit(0) and logit(1) are
#: infinite. 1e-7 is below float32's step just under 1, so the opacity reads back unchanged.
OPACITY_MARGIN = 1e-7


# --- detection -------------------------------------------------------------------------------


def is_capture_ply(path: str | Path) -> bool:
    """Whether a PLY file holds a Gaussian-splat capture (3DGS, 2DGS, or the compressed layout
    the reader refuses by name) rather than surfels or a mesh: its ``vertex`` element has a
    property only captures have (f_dc_0, opacity, scale_0, rot_0). False for anything
    unreadable: the surfel reader then gives its own error."""
    elements = read_ply_header(Path(path))
    if elements is None or any(mesh in elements for mesh in MESH_ELEMENTS):
        return False
    return not CAPTURE_MARKERS.isdisjoint(elements.get("vertex", ()))


# --- reading ---------------------------------------------------------------------------------


def _rest_count(path: Path, names: set[str]) -> int:
    """How many f_rest_* properties, checked to number 0..n-1 and to make a degree."""
    rest = sorted(name for name in names if name.startswith(REST_PREFIX))
    expected = [f"{REST_PREFIX}{i}" for i in range(len(rest))]
    missing = sorted(set(expected) - set(rest), key=expected.index)
    if missing:
        raise input_error(path, f"missing (the {len(rest)} f_rest_* properties must be "
                          f"f_rest_0 to f_rest_{len(rest) - 1})", field=missing[0])
    if len(rest) not in (0, 9, 24, 45):
        raise input_error(path, f"{len(rest)} f_rest_* properties make no SH degree: 3 channels "
                          "× ((degree + 1)² − 1) is 0, 9, 24 or 45 for degrees 0 to 3",
                          field=REST_PREFIX + "*")
    return len(rest)


def read_capture_ply(path: Path) -> Capture:
    """A 3DGS or 2DGS capture from a PLY file (layout in the module docstring); its kind is
    "2dgs" when the file has scale_0 and scale_1 but no scale_2 (the third scale is then 0).

    One-line DofsplatErrors name the file (and the first bad row and its field) for an
    unreadable, truncated or empty file, the compressed layout, missing properties, list
    properties, f_rest counts that are no degree, NaN/Inf, log-scales whose exp overflows and
    zero quaternions."""
    if path.stat().st_size == 0:  # plyfile would only say that the header does not parse
        raise input_error(path, "empty file: no splats")
    ply = read_ply(path)
    if "vertex" not in [el.name for el in ply.elements]:
        raise input_error(path, "no 'vertex' element: not a capture PLY", field="vertex")
    data = ply["vertex"].data
    names = set(data.dtype.names or ())
    if "packed_position" in names:
        raise input_error(path, "a compressed PLY (PlayCanvas/SuperSplat 'packed_*' layout) is "
                          "not read: decompress it to the 3DGS layout first",
                          field="packed_position")
    kind = "2dgs" if "scale_2" not in names and "scale_1" in names else "3dgs"
    scale_fields = SCALE_FIELDS[kind]
    required = [*POSITION_FIELDS, *DC_FIELDS, OPACITY_FIELD, *scale_fields, *ROTATION_FIELDS]
    missing = [name for name in required if name not in names]
    if missing:
        raise input_error(path, f"missing (a {kind.upper()} capture PLY needs x y z, "
                          f"f_dc_0..2, opacity, scale_0..{len(scale_fields) - 1}, rot_0..3)",
                          field=" ".join(missing))
    rest_count = _rest_count(path, names)
    rest_fields = [f"{REST_PREFIX}{i}" for i in range(rest_count)]
    for name in required + rest_fields:
        if data.dtype[name].kind not in "biuf" or data.dtype[name].shape:
            raise input_error(path, "must be a scalar numeric property, not a list", field=name)
    n = len(data)
    if n == 0:
        raise input_error(path, "no splats (an empty vertex element): nothing to render")

    bad = CaptureRows(path)
    position = np.stack([bad.finite(name, data[name]) for name in POSITION_FIELDS], axis=1)
    per_channel = rest_count // 3
    sh = np.empty((n, 1 + per_channel, 3), np.float32)
    for channel, name in enumerate(DC_FIELDS):
        sh[:, 0, channel] = bad.finite(name, data[name], np.float32)
    for i, name in enumerate(rest_fields):
        channel, k = divmod(i, per_channel)  # channel-major: all red first
        sh[:, 1 + k, channel] = bad.finite(name, data[name], np.float32)
    opacity = bad.opacity_from_logit(OPACITY_FIELD, data[OPACITY_FIELD])
    scale = np.zeros((n, 3))
    scale[:, : len(scale_fields)] = bad.scale_from_log(
        list(scale_fields), [data[name] for name in scale_fields])
    quaternion = np.stack([bad.finite(name, data[name]) for name in ROTATION_FIELDS], axis=1)
    rotation = bad.unit_quaternion(" ".join(ROTATION_FIELDS), quaternion)
    bad.raise_if_any()
    return Capture(position, scale, rotation, opacity, sh, kind)


# --- writing ---------------------------------------------------------------------------------


def ply_data(path: Path, capture: Capture, layout: str) -> PlyData:
    """``capture`` as PLY data in the "3dgs" or "2dgs" layout (float32, binary little-endian)
    that :func:`read_capture_ply` reads back to within float32 rounding. The 2DGS layout keeps
    the first two scales (a 3D Gaussian written so is flattened onto its first two axes). A
    scale of 0 has no log: the 3DGS layout refuses it, naming the first such row."""
    scale_fields = SCALE_FIELDS[layout]
    scale = capture.scale[:, : len(scale_fields)]
    zero = np.flatnonzero(np.any(scale <= 0, axis=1))
    if len(zero):
        row = int(zero[0])
        axis = int(np.argmax(scale[row] <= 0))
        raise DofsplatError(f"{path}: cannot write row {row}: scale_{axis} is 0, which the "
                            f"{layout.upper()} layout stores as a log; write a 2DGS disc as "
                            "'2dgs' or give its third axis a small scale")
    per_channel = capture.sh.shape[1] - 1
    rest_fields = [f"{REST_PREFIX}{i}" for i in range(3 * per_channel)]
    fields = [*POSITION_FIELDS, *NORMAL_FIELDS, *DC_FIELDS, *rest_fields, OPACITY_FIELD,
              *scale_fields, *ROTATION_FIELDS]
    out = np.zeros(len(capture), dtype=[(name, "<f4") for name in fields])
    with np.errstate(over="ignore"):  # what float32 cannot hold is refused by the caller
        for axis, name in enumerate(POSITION_FIELDS):
            out[name] = capture.position[:, axis]
    for channel, name in enumerate(DC_FIELDS):
        out[name] = capture.sh[:, 0, channel]
    rest = capture.sh[:, 1:, :].transpose(0, 2, 1).reshape(len(capture), -1)  # channel-major
    for i, name in enumerate(rest_fields):
        out[name] = rest[:, i]
    out[OPACITY_FIELD] = logit(np.clip(capture.opacity, OPACITY_MARGIN, 1 - OPACITY_MARGIN))
    for axis, name in enumerate(scale_fields):
        out[name] = np.log(scale[:, axis])
    for axis, name in enumerate(ROTATION_FIELDS):
        out[name] = capture.rotation[:, axis]
    return PlyData([PlyElement.describe(out, "vertex")], text=False, byte_order="<")
