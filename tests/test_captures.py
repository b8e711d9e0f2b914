"""Gaussian-splat captures (issue 15): 3DGS / 2DGS PLY and .splat round trips, the 3DGS
spherical harmonics against a brute-force basis, a one-line error for every bad input, format
detection, and the committed sample captures held equal to their generator."""

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from plyfile import PlyData, PlyElement
from scipy.special import lpmv

from dofsplat.captures import Capture, display_to_linear
from dofsplat.captures.files import is_capture_ply, read_capture, write_capture
from dofsplat.captures.rotation import matrix_to_quaternion, quaternion_to_matrix
from dofsplat.captures.samples import (
    MAX_ELONGATION,
    SAMPLE_FILES,
    make_sample_capture,
    write_sample_captures,
)
from dofsplat.captures.sh import (
    SH_C0,
    SH_C1,
    SH_C2,
    SH_C3,
    sh_basis,
    sh_to_display_color,
)
from dofsplat.captures.splat import COLOR_STEP, QUATERNION_STEP
from dofsplat.captures.transform import transform_capture
from dofsplat.errors import DofsplatError
from dofsplat.surfels import Surfels
from dofsplat.surfels.ply import srgb_to_linear, write_surfel_ply

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "scenes" / "captures"
#: The reference's vertex properties in file order (graphdeco-inria/gaussian-splatting
#: GaussianModel.construct_list_of_attributes at SH degree 3).
REFERENCE_3DGS_PROPERTIES = (
    ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
    + [f"f_rest_{i}" for i in range(45)]
    + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
)


def random_capture(n: int, degree: int, seed: int = 0, kind: str = "3dgs") -> Capture:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    scale = np.exp(rng.uniform(-6, 1, (n, 3)))
    if kind == "2dgs":
        scale[:, 2] = 0
    return Capture(
        position=rng.normal(size=(n, 3)) * 10,
        scale=scale,
        rotation=q / np.linalg.norm(q, axis=1, keepdims=True),
        opacity=rng.uniform(0.001, 0.999, n),
        sh=rng.normal(size=(n, (degree + 1) ** 2, 3)) * 0.5,
        kind=kind,
    )


def same_rotation(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    """Quaternions equal up to the sign (q and -q are one rotation)."""
    sign = np.where(np.sum(a * b, axis=1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, sign * b, atol=atol)


def write_vertices(path: Path, columns: dict, *, text: bool = False, extra=()) -> Path:
    """A PLY whose vertex element has the given columns (name -> array, in that order)."""
    n = len(next(iter(columns.values())))
    data = np.empty(n, dtype=[(name, np.asarray(col).dtype) for name, col in columns.items()])
    for name, col in columns.items():
        data[name] = col
    PlyData([PlyElement.describe(data, "vertex"), *extra], text=text).write(str(path))
    return path


def gaussian_columns(n: int = 8, rest: int = 9) -> dict:
    """Valid 3DGS columns (float32), in the reference order, with ``rest`` f_rest values."""
    rng = np.random.default_rng(1)
    f4 = np.float32
    columns = {name: rng.normal(size=n).astype(f4) for name in ("x", "y", "z")}
    columns |= {name: np.zeros(n, f4) for name in ("nx", "ny", "nz")}
    columns |= {f"f_dc_{c}": rng.normal(size=n).astype(f4) for c in range(3)}
    columns |= {f"f_rest_{i}": rng.normal(size=n).astype(f4) * 0.1 for i in range(rest)}
    columns["opacity"] = rng.normal(size=n).astype(f4)
    columns |= {f"scale_{a}": rng.uniform(-5, -2, n).astype(f4) for a in range(3)}
    columns |= {f"rot_{a}": rng.normal(size=n).astype(f4) for a in range(4)}
    return columns


def expect_error(path: Path, *parts: str) -> str:
    with pytest.raises(DofsplatError) as info:
        read_capture(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    for part in parts:
        assert part in message, message
    return message


# --- round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_3dgs_round_trip_within_float32(tmp_path, degree):
    original = random_capture(500, degree, seed=degree)
    path = write_capture(tmp_path / "c.ply", original, "3dgs")
    back = read_capture(path)
    assert (back.kind, back.degree, len(back)) == ("3dgs", degree, 500)
    np.testing.assert_array_equal(back.position, original.position.astype(np.float32))
    np.testing.assert_array_equal(back.sh, original.sh)  # linear and float32 already
    # The log is stored in float32: off by half its ulp, 2⁻²⁴·|log s| <= 5e-7 for |log s| <= 8.
    np.testing.assert_allclose(back.scale, original.scale, rtol=5e-7)
    np.testing.assert_allclose(back.opacity, original.opacity, atol=1e-7)  # logit in float32
    same_rotation(back.rotation, original.rotation, atol=2e-7)


def test_2dgs_round_trip_keeps_two_scales(tmp_path):
    original = random_capture(300, 1, kind="2dgs")
    back = read_capture(write_capture(tmp_path / "d.ply", original))  # format from the kind
    header = PlyData.read(str(tmp_path / "d.ply"))["vertex"].data.dtype.names
    assert "scale_1" in header and "scale_2" not in header
    assert back.kind == "2dgs"
    np.testing.assert_array_equal(back.scale[:, 2], 0)
    np.testing.assert_allclose(back.scale, original.scale, rtol=5e-7)
    np.testing.assert_array_equal(back.sh, original.sh)
    # A 3D Gaussian written as 2DGS is flattened onto its first two axes.
    flattened = read_capture(write_capture(tmp_path / "f.ply", random_capture(5, 0), "2dgs"))
    np.testing.assert_array_equal(flattened.scale[:, 2], 0)


def test_splat_round_trip_within_its_quantisation(tmp_path):
    original = random_capture(2000, 2)
    original.sh[:, 0] = (np.random.default_rng(3).uniform(0, 1, (2000, 3)) - 0.5) / SH_C0
    back = read_capture(write_capture(tmp_path / "s.splat", original))
    assert (back.kind, back.degree) == ("splat", 0)
    assert (tmp_path / "s.splat").stat().st_size == 32 * 2000
    np.testing.assert_array_equal(back.position, original.position.astype(np.float32))
    np.testing.assert_array_equal(back.scale, original.scale.astype(np.float32))
    display = 0.5 + SH_C0 * back.sh[:, 0].astype(np.float64)
    want = 0.5 + SH_C0 * original.sh[:, 0].astype(np.float64)
    assert np.abs(display - want).max() <= COLOR_STEP / 2 + 1e-6  # rounded to 1/255
    assert np.abs(back.opacity - original.opacity).max() <= COLOR_STEP / 2 + 1e-12
    # Each component within half a 1/128 step, then renormalised: within one step.
    same_rotation(back.rotation, original.rotation, atol=QUATERNION_STEP)
    # Colour and opacity bytes survive a read and a write unchanged.
    again = write_capture(tmp_path / "again.splat", back)
    first = np.fromfile(tmp_path / "s.splat", np.uint8).reshape(-1, 32)
    second = np.fromfile(again, np.uint8).reshape(-1, 32)
    np.testing.assert_array_equal(first[:, :28], second[:, :28])


def test_splat_record_layout_is_antimatter15s(tmp_path):
    """Hand-made records: position, linear scales, RGBA display bytes, quaternion bytes w x y z
    as (q + 1)·128 (antimatter15/splat main.js reads byte 28 as w)."""
    half = math.sqrt(0.5)  # a quarter turn about +z: w = z = √½
    quaternion = [round(c * 128 + 128) for c in (half, 0.0, 0.0, half)]
    record = struct.pack("<3f3f4B4B", 1.0, 2.0, 3.0, 0.1, 0.2, 0.0, 255, 0, 128, 64, *quaternion)
    (tmp_path / "one.splat").write_bytes(record * 2)
    capture = read_capture(tmp_path / "one.splat")
    np.testing.assert_array_equal(capture.position[0], (1, 2, 3))
    np.testing.assert_allclose(capture.scale[0], (0.1, 0.2, 0), rtol=1e-7)
    display = 0.5 + SH_C0 * capture.sh[0, 0].astype(np.float64)
    np.testing.assert_allclose(display, (1.0, 0.0, 128 / 255), atol=1e-6)
    assert capture.opacity[0] == pytest.approx(64 / 255)
    turned_x = quaternion_to_matrix(capture.rotation[:1])[0] @ (1, 0, 0)
    np.testing.assert_allclose(turned_x, (0, 1, 0), atol=QUATERNION_STEP)  # x -> y about z


def test_3dgs_layout_decodes_logit_log_quaternion_and_channel_major_rest(tmp_path):
    columns = gaussian_columns(n=3, rest=45)
    columns["opacity"][:] = (0.0, 2.0, -2.0)
    columns["scale_0"][:] = np.log(0.25)
    columns["rot_0"][:], columns["rot_1"][:], columns["rot_2"][:], columns["rot_3"][:] = 2, 0, 0, 0
    for i in range(45):
        columns[f"f_rest_{i}"][:] = i  # coefficient k of channel c is f_rest_{15c + k - 1}
    capture = read_capture(write_vertices(tmp_path / "g.ply", columns))
    assert capture.degree == 3
    np.testing.assert_allclose(capture.opacity, 1 / (1 + np.exp(-np.array([0.0, 2.0, -2.0]))))
    np.testing.assert_allclose(capture.scale[:, 0], 0.25, rtol=1e-7)
    np.testing.assert_array_equal(capture.rotation, [[1, 0, 0, 0]] * 3)
    for channel in range(3):
        np.testing.assert_array_equal(capture.sh[0, 1:, channel], np.arange(15) + 15 * channel)
        np.testing.assert_array_equal(capture.sh[:, 0, channel], columns[f"f_dc_{channel}"])


def test_writer_header_is_the_reference_layout(tmp_path):
    path = write_capture(tmp_path / "h.ply", random_capture(4, 3))
    ply = PlyData.read(str(path))
    assert [p.name for p in ply["vertex"].properties] == REFERENCE_3DGS_PROPERTIES
    assert {p.val_dtype for p in ply["vertex"].properties} == {"f4"}
    assert ply.byte_order == "<" and not ply.text


def test_ascii_and_double_plys_are_read(tmp_path):
    columns = {k: v.astype(np.float64) for k, v in gaussian_columns(n=5).items()}
    binary = read_capture(write_vertices(tmp_path / "b.ply", columns))
    text = read_capture(write_vertices(tmp_path / "t.ply", columns, text=True))
    np.testing.assert_allclose(text.position, binary.position)
    np.testing.assert_allclose(text.sh, binary.sh)


def test_writes_are_atomic_and_refuse_what_they_cannot_store(tmp_path):
    capture = random_capture(10, 1)
    write_capture(tmp_path / "a.ply", capture)
    write_capture(tmp_path / "a.ply", capture)  # over an existing file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.ply"]  # no temporary left
    with pytest.raises(DofsplatError, match="does not exist"):
        write_capture(tmp_path / "missing" / "a.ply", capture)
    with pytest.raises(DofsplatError, match=r"written to a \.splat file"):
        write_capture(tmp_path / "a.ply", capture, "splat")
    with pytest.raises(DofsplatError, match="row 0: scale_2 is 0"):
        write_capture(tmp_path / "z.ply", random_capture(3, 0, kind="2dgs"), "3dgs")
    capture.position[7, 1] = 1e39  # beyond float32
    with pytest.raises(DofsplatError, match="row 7, field 'y'"):
        write_capture(tmp_path / "big.ply", capture)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.ply"]


# --- the capture --------------------------------------------------------------------------------


def test_capture_covariance_subset_concatenate():
    capture = random_capture(50, 1)
    rotation = quaternion_to_matrix(capture.rotation)
    expected = np.stack([r @ np.diag(s**2) @ r.T for r, s in zip(rotation, capture.scale,
                                                                  strict=True)])
    np.testing.assert_allclose(capture.covariance(), expected, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(rotation @ rotation.transpose(0, 2, 1),
                               np.broadcast_to(np.eye(3), (50, 3, 3)), atol=1e-12)
    same_rotation(matrix_to_quaternion(rotation), capture.rotation, atol=1e-12)

    copied = capture.copy()
    copied.sh[:] = 0
    copied.position[:] = 0
    assert np.any(capture.sh != 0) and np.any(capture.position != 0)

    part = capture.subset(np.arange(10))
    joined = Capture.concatenate([part, random_capture(5, 3)])
    assert (len(joined), joined.degree) == (15, 3)
    np.testing.assert_array_equal(joined.sh[:10, :4], part.sh)
    np.testing.assert_array_equal(joined.sh[:10, 4:], 0)  # padding adds nothing
    with pytest.raises(ValueError, match="different kinds"):
        Capture.concatenate([part, random_capture(5, 1, kind="2dgs")])
    with pytest.raises(ValueError, match="no degree"):
        Capture(capture.position, capture.scale, capture.rotation, capture.opacity,
                np.zeros((50, 5, 3)))


# --- spherical harmonics ------------------------------------------------------------------------


def test_sh_constants_are_the_references_and_their_closed_forms():
    root_pi = math.sqrt(math.pi)
    assert SH_C0 == 0.28209479177387814 == pytest.approx(1 / (2 * root_pi), rel=1e-15)
    assert SH_C1 == 0.4886025119029199 == pytest.approx(math.sqrt(3) / (2 * root_pi), rel=1e-15)
    c2 = (math.sqrt(15) / 2, -math.sqrt(15) / 2, math.sqrt(5) / 4, -math.sqrt(15) / 2,
          math.sqrt(15) / 4)
    c3 = (-math.sqrt(35 / 2) / 4, math.sqrt(105) / 2, -math.sqrt(21 / 2) / 4, math.sqrt(7) / 4,
          -math.sqrt(21 / 2) / 4, math.sqrt(105) / 4, -math.sqrt(35 / 2) / 4)
    np.testing.assert_allclose(SH_C2, np.array(c2) / root_pi, rtol=1e-15)
    np.testing.assert_allclose(SH_C3, np.array(c3) / root_pi, rtol=1e-15)


def unit_directions(n: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def brute_force_basis(directions: np.ndarray, degree: int) -> np.ndarray:
    """Real harmonics from scipy's associated Legendre functions, which carry the Condon–Shortley
    phase (-1)^m: exactly the 3DGS basis (order m = -l..l within each degree)."""
    x, y, z = directions.T
    polar, azimuth = np.arccos(np.clip(z, -1, 1)), np.arctan2(y, x)
    columns = []
    for l in range(degree + 1):  # noqa: E741 (the degree's usual name)
        for m in range(-l, l + 1):
            a = abs(m)
            norm = math.sqrt((2 * l + 1) / (4 * math.pi)
                             * math.factorial(l - a) / math.factorial(l + a))
            legendre = norm * lpmv(a, l, np.cos(polar))
            if m == 0:
                columns.append(legendre)
            else:
                trig = np.cos(a * azimuth) if m > 0 else np.sin(a * azimuth)
                columns.append(math.sqrt(2) * legendre * trig)
    return np.stack(columns, axis=1)


def test_sh_basis_matches_brute_force_legendre():
    d = unit_directions(400)
    np.testing.assert_allclose(sh_basis(d, 3), brute_force_basis(d, 3), atol=1e-12)
    for degree in range(3):  # lower degrees are the leading columns
        np.testing.assert_array_equal(sh_basis(d, degree), sh_basis(d, 3)[:, : (degree + 1) ** 2])


def test_sh_basis_is_orthonormal_over_the_sphere():
    """Gauss–Legendre in cos(polar) × uniform azimuth: exact for the degree-6 products."""
    nodes, weights = np.polynomial.legendre.leggauss(12)
    azimuth = np.arange(24) * 2 * math.pi / 24
    z, phi = np.meshgrid(nodes, azimuth, indexing="ij")
    ring = np.sqrt(1 - z * z)
    d = np.stack([ring * np.cos(phi), ring * np.sin(phi), z], axis=-1).reshape(-1, 3)
    w = np.repeat(weights, 24) * (2 * math.pi / 24)
    basis = sh_basis(d, 3)
    np.testing.assert_allclose(basis.T @ (w[:, None] * basis), np.eye(16), atol=1e-12)


def test_degree_0_colour_is_constant_and_clamped_below_only():
    sh = np.array([[[1.0, -3.0, 4.0]]])
    for d in unit_directions(5):
        np.testing.assert_allclose(sh_to_display_color(sh, d),
                                   [[0.5 + SH_C0, 0.0, 0.5 + 4 * SH_C0]])  # no clamp above 1


def test_degree_1_colour_follows_the_view_direction():
    """Direction from the eye to the splat: with only the x coefficient (k = 3, Y = -C1·x), a
    splat seen looking along +x is darker than seen along -x, by 2·C1·c."""
    c = 0.4
    sh = np.zeros((2, 4, 3))
    sh[:, 3, :] = c
    color = sh_to_display_color(sh, np.array([[1.0, 0, 0], [-7.0, 0, 0]]))  # not unit: normalised
    np.testing.assert_allclose(color[:, 0], [0.5 - SH_C1 * c, 0.5 + SH_C1 * c])
    rng = np.random.default_rng(5)
    sh = rng.normal(size=(300, 16, 3)) * 0.2
    d = unit_directions(300, seed=6)
    expected = np.maximum(0.5 + np.einsum("nk,nkc->nc", brute_force_basis(d, 3), sh), 0)
    np.testing.assert_allclose(sh_to_display_color(sh, d * 3.0), expected, atol=1e-12)


def test_display_to_linear_is_the_srgb_decode():
    values = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(display_to_linear(values), srgb_to_linear(values))


# --- bad input -----------------------------------------------------------------------------------


def test_missing_fields_are_named(tmp_path):
    columns = gaussian_columns()
    del columns["opacity"], columns["rot_3"]
    expect_error(write_vertices(tmp_path / "m.ply", columns), "field 'opacity rot_3'", "missing")


@pytest.mark.parametrize(("field", "row", "value"), [
    ("x", 2, np.inf), ("f_dc_1", 4, np.nan), ("f_rest_7", 5, np.nan), ("opacity", 1, -np.inf),
    ("scale_2", 6, np.nan), ("rot_1", 3, np.nan),
])
def test_non_finite_values_name_row_and_field(tmp_path, field, row, value):
    columns = gaussian_columns()
    columns[field][row] = value
    expect_error(write_vertices(tmp_path / "n.ply", columns), f"row {row}, field '{field}'",
                 "not a finite")


def test_first_bad_row_is_reported(tmp_path):
    columns = gaussian_columns()
    columns["rot_2"][6] = np.nan
    columns["y"][3] = np.nan
    expect_error(write_vertices(tmp_path / "two.ply", columns), "row 3, field 'y'")


def test_zero_quaternion(tmp_path):
    columns = gaussian_columns()
    for a in range(4):
        columns[f"rot_{a}"][4] = 0
    expect_error(write_vertices(tmp_path / "q.ply", columns),
                 "row 4, field 'rot_0 rot_1 rot_2 rot_3'", "zero quaternion")


def test_overflowing_log_scale(tmp_path):
    columns = gaussian_columns()
    columns["scale_1"][5] = 800.0  # exp(800) is inf even in float64
    expect_error(write_vertices(tmp_path / "s.ply", columns), "row 5, field 'scale_1'",
                 "overflows")


@pytest.mark.parametrize("rest", [3, 10, 44])
def test_f_rest_counts_that_are_no_degree(tmp_path, rest):
    expect_error(write_vertices(tmp_path / "r.ply", gaussian_columns(rest=rest)),
                 "field 'f_rest_*'", f"{rest} f_rest_* properties make no SH degree")


def test_f_rest_numbering_gap(tmp_path):
    columns = gaussian_columns(rest=10)
    del columns["f_rest_4"]
    expect_error(write_vertices(tmp_path / "gap.ply", columns), "field 'f_rest_4'", "missing")


def test_truncated_plys(tmp_path):
    path = write_capture(tmp_path / "cut.ply", random_capture(100, 1))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 250])  # 104-byte rows: row 97 is the first cut short
    expect_error(path, "truncated", "row 97")
    text = write_vertices(tmp_path / "cut_text.ply", gaussian_columns(n=6), text=True)
    lines = text.read_bytes().splitlines(keepends=True)
    text.write_bytes(b"".join(lines[:-2]))  # the last two rows gone
    expect_error(text, "truncated", "row 4")


def test_truncated_splat(tmp_path):
    path = write_capture(tmp_path / "cut.splat", random_capture(6, 0))
    path.write_bytes(path.read_bytes()[:-9])
    expect_error(path, "row 5", "truncated", "23 bytes")


def test_empty_files(tmp_path):
    for name in ("e.ply", "e.splat"):
        (tmp_path / name).write_bytes(b"")
        expect_error(tmp_path / name, "empty")
    columns = {k: v[:0] for k, v in gaussian_columns().items()}
    expect_error(write_vertices(tmp_path / "none.ply", columns), "no splats")


def test_bad_splat_records(tmp_path):
    records = np.frombuffer(
        write_capture(tmp_path / "ok.splat", random_capture(5, 0)).read_bytes(), np.uint8
    ).reshape(5, 32).copy()
    zero_rotation = records.copy()
    zero_rotation[2, 28:] = 128
    (tmp_path / "q.splat").write_bytes(zero_rotation.tobytes())
    expect_error(tmp_path / "q.splat", "row 2, field 'rotation'", "zero quaternion")
    nan_position = records.copy()
    nan_position[3, 4:8] = np.frombuffer(np.float32(np.nan).tobytes(), np.uint8)
    (tmp_path / "n.splat").write_bytes(nan_position.tobytes())
    expect_error(tmp_path / "n.splat", "row 3, field 'y'", "not a finite")
    negative = records.copy()
    negative[1, 20:24] = np.frombuffer(np.float32(-1).tobytes(), np.uint8)
    (tmp_path / "s.splat").write_bytes(negative.tobytes())
    expect_error(tmp_path / "s.splat", "row 1, field 'scale_2'", "negative")


def test_unreadable_and_unsupported_files(tmp_path):
    (tmp_path / "junk.ply").write_bytes(b"not a ply at all")
    expect_error(tmp_path / "junk.ply", "not a readable PLY file")
    expect_error(tmp_path / "absent.splat", "no such file")
    (tmp_path / "c.txt").write_text("x")
    expect_error(tmp_path / "c.txt", "unknown capture file extension")
    packed = {"packed_position": np.zeros(3, np.uint32), "packed_rotation": np.zeros(3, np.uint32)}
    chunk = PlyElement.describe(np.zeros(1, [("min_x", "f4")]), "chunk")
    path = write_vertices(tmp_path / "compressed.ply", packed, extra=[chunk])
    assert is_capture_ply(path)
    expect_error(path, "field 'packed_position'", "compressed PLY")


# --- detection -----------------------------------------------------------------------------------


def test_detection(tmp_path):
    surfels = Surfels(np.random.default_rng(0).normal(size=(20, 3)), np.tile((0, 0, 1.0), (20, 1)),
                      np.full(20, 0.1), np.full((20, 3), 0.5))
    write_surfel_ply(tmp_path / "surfels.ply", surfels)
    assert not is_capture_ply(tmp_path / "surfels.ply")
    assert is_capture_ply(write_capture(tmp_path / "g.ply", random_capture(5, 1)))
    assert is_capture_ply(write_capture(tmp_path / "d.ply", random_capture(5, 1, kind="2dgs")))
    assert read_capture(tmp_path / "d.ply").kind == "2dgs"
    face = PlyElement.describe(np.array([([0, 1, 2],)], [("vertex_indices", "i4", (3,))]), "face")
    mesh = write_vertices(tmp_path / "mesh.ply", gaussian_columns(n=3), extra=[face])
    assert not is_capture_ply(mesh)
    (tmp_path / "junk.ply").write_bytes(b"\x00" * 64)
    assert not is_capture_ply(tmp_path / "junk.ply")
    assert not is_capture_ply(tmp_path / "absent.ply")


# --- the sample captures -------------------------------------------------------------------------


def test_committed_samples_are_the_generators(tmp_path):
    written = write_sample_captures(tmp_path)
    for format, name in SAMPLE_FILES.items():
        committed = SAMPLES / name
        assert committed.stat().st_size < 1_000_000
        assert written[format].read_bytes() == committed.read_bytes(), (
            f"{committed} differs from the generator: run python tools/make_captures.py")


def test_sample_is_flat_anisotropic_view_dependent_and_mostly_opaque():
    capture = make_sample_capture()
    assert 3000 <= len(capture) <= 20_000 and capture.degree == 1
    assert capture.sh.dtype == np.float32
    ratio = capture.scale[:, 0] / capture.scale[:, 1]
    assert ratio.min() >= 1 and ratio.max() <= MAX_ELONGATION and ratio.max() > 2.5
    assert np.all(capture.scale[:, 2] < 0.05 * capture.scale[:, 1])
    floor = np.abs(capture.position[:, 1]) < 1e-12
    third_axis = quaternion_to_matrix(capture.rotation[floor])[:, :, 2]
    np.testing.assert_allclose(third_axis, np.tile((0, 1.0, 0), (floor.sum(), 1)), atol=1e-12)
    assert np.mean(capture.opacity > 0.9) > 0.8 and capture.opacity.min() < 0.5
    head_on = sh_to_display_color(capture.sh[floor], (0, -1.0, 0))
    grazing = sh_to_display_color(capture.sh[floor], (1.0, 0, 0))
    np.testing.assert_allclose(head_on - grazing, np.tile(SH_C1 * np.array((0.2, 0.17, 0.12)),
                                                          (floor.sum(), 1)), atol=1e-6)
    assert np.array_equal(make_sample_capture().sh, capture.sh)  # deterministic


# --- placing a capture ---------------------------------------------------------------------------


def test_transform_turns_geometry_and_view_dependent_colour():
    capture = random_capture(200, 3, seed=9)
    angle = 0.7
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    r = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k  # Rodrigues
    placed = transform_capture(capture, r, scale=2.5, translate=(1.0, -2.0, 3.0))
    np.testing.assert_allclose(placed.position, 2.5 * capture.position @ r.T + (1, -2, 3))
    np.testing.assert_allclose(placed.covariance(),
                               6.25 * r @ capture.covariance() @ r.T, rtol=1e-9, atol=1e-15)
    eye = np.array([0.3, 4.0, -1.0])
    world_eye = 2.5 * r @ eye + (1, -2, 3)
    before = sh_to_display_color(capture.sh, capture.position - eye)
    after = sh_to_display_color(placed.sh, placed.position - world_eye)
    np.testing.assert_allclose(after, before, atol=2e-6)  # the coefficients are float32
    with pytest.raises(ValueError, match="proper rotation"):
        transform_capture(capture, np.diag([1.0, 1.0, -1.0]))


def test_an_unturned_capture_keeps_its_rotations_and_colours_exactly():
    """No rotation (a model placed by scale and translation alone): the quaternions and SH
    coefficients are the file's, bit for bit (no fit, no round trip through matrices)."""
    capture = random_capture(50, 2, seed=4)
    placed = transform_capture(capture, np.eye(3), scale=2.0, translate=(0.5, 0.0, -1.0))
    assert np.array_equal(placed.rotation, capture.rotation)
    assert np.array_equal(placed.sh, capture.sh) and placed.sh is not capture.sh
    np.testing.assert_allclose(placed.position, 2.0 * capture.position + (0.5, 0.0, -1.0))
    np.testing.assert_allclose(placed.scale, 2.0 * capture.scale)
