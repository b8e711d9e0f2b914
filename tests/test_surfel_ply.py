"""Surfel PLY input/output: round trips, colour decoding, and a clear error for every bad input."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plyfile import PlyData, PlyElement

from dofsplat.colour import srgb_to_linear
from dofsplat.errors import DofsplatError, DofsplatWarning
from dofsplat.surfels import Surfels
from dofsplat.surfels import ply as ply_module
from dofsplat.surfels.estimate import estimate_radii
from dofsplat.surfels.ply import read_surfel_ply, write_surfel_ply


def write_vertices(path: Path, columns: dict, *, text: bool = False, extra=()) -> Path:
    """A PLY whose vertex element has the given columns (name -> array with its dtype)."""
    n = len(next(iter(columns.values()))) if columns else 0
    data = np.empty(n, dtype=[(name, np.asarray(col).dtype) for name, col in columns.items()])
    for name, col in columns.items():
        data[name] = col
    PlyData([PlyElement.describe(data, "vertex"), *extra], text=text).write(str(path))
    return path


def grid_xyz(n: int = 10, spacing: float = 0.1) -> dict:
    """An n x n grid in the z = 0 plane, float32 x y z columns."""
    u, v = np.meshgrid(np.arange(n) * spacing, np.arange(n) * spacing)
    zeros = np.zeros(n * n, np.float32)
    return {"x": u.ravel().astype(np.float32), "y": v.ravel().astype(np.float32), "z": zeros}


def random_surfels(n: int, seed: int, with_area: bool = True) -> Surfels:
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return Surfels(
        position=rng.normal(size=(n, 3)) * 100 + 1e6,  # far from the origin: needs doubles
        normal=normal,
        radius=rng.uniform(0.01, 2.0, n),
        color=rng.uniform(0, 1, (n, 3)),
        alpha=rng.uniform(0, 1, n),
        area=rng.uniform(1e-4, 1.0, n) if with_area else None,
    )


def assert_same_surfels(a: Surfels, b: Surfels) -> None:
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_allclose(a.normal, b.normal, atol=1e-6)  # renormalised on read
    for name in ("radius", "color", "alpha"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    if a.area is not None:
        np.testing.assert_array_equal(a.area, b.area)


# --- round trips -----------------------------------------------------------------------------


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(n=st.integers(0, 40), seed=st.integers(0, 2**16), binary=st.booleans(), area=st.booleans())
def test_round_trip_preserves_every_field(
    tmp_path: Path, n: int, seed: int, binary: bool, area: bool
):
    surfels = random_surfels(n, seed, with_area=area)
    path = tmp_path / "s.ply"
    write_surfel_ply(path, surfels, binary=binary)
    back = read_surfel_ply(path, compute_area=False)
    assert_same_surfels(surfels, back)
    assert (back.area is None) == (not area)


@pytest.mark.parametrize("binary", [True, False])
def test_stored_area_is_read_not_recomputed(tmp_path: Path, binary: bool):
    surfels = random_surfels(30, 1)
    surfels.area[:] = 7.0
    write_surfel_ply(tmp_path / "a.ply", surfels, binary=binary)
    np.testing.assert_array_equal(read_surfel_ply(tmp_path / "a.ply").area, 7.0)


def test_area_is_computed_only_when_asked(tmp_path: Path):
    path = write_vertices(tmp_path / "g.ply", grid_xyz())
    assert read_surfel_ply(path, compute_area=False).area is None
    area = read_surfel_ply(path).area
    assert area.shape == (100,) and np.all(np.isfinite(area)) and np.all(area > 0)


def test_write_is_atomic_and_leaves_no_temporary(tmp_path: Path, monkeypatch):
    path = tmp_path / "s.ply"
    write_surfel_ply(path, random_surfels(5, 0))
    before = path.read_bytes()

    def fail(self, stream):
        stream.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ply_module.PlyData, "write", fail)
    with pytest.raises(DofsplatError, match="No space left"):
        write_surfel_ply(path, random_surfels(9, 1))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.ply"]


def test_write_into_a_missing_folder_is_a_clear_error(tmp_path: Path):
    with pytest.raises(DofsplatError, match="cannot write"):
        write_surfel_ply(tmp_path / "nope" / "s.ply", random_surfels(3, 0))


# --- colours ---------------------------------------------------------------------------------


def test_uchar_colours_are_srgb_decoded(tmp_path: Path):
    values = np.array([0, 10, 128, 255], np.uint8)
    cols = {"x": np.arange(4, dtype=np.float32), "y": np.zeros(4, np.float32)}
    cols |= {"z": np.zeros(4, np.float32), "red": values, "green": values[::-1]}
    cols |= {"blue": values, "alpha": values}
    s = read_surfel_ply(write_vertices(tmp_path / "c.ply", cols))
    np.testing.assert_allclose(s.color[:, 0], [0.0, 10 / 255 / 12.92, 0.21586, 1.0], atol=1e-5)
    np.testing.assert_allclose(s.color[:, 1], s.color[::-1, 0])
    np.testing.assert_allclose(s.alpha, values / 255.0, rtol=1e-6)  # alpha is not sRGB


def test_srgb_eotf_matches_the_standard():
    c = np.linspace(0, 1, 1001)
    lin = srgb_to_linear(c)
    assert np.all(np.diff(lin) > 0) and lin[0] == 0 and math.isclose(lin[-1], 1.0)
    np.testing.assert_allclose(srgb_to_linear([0.5]), [0.214041], atol=1e-6)


def test_float_colours_are_kept_linear(tmp_path: Path):
    cols = grid_xyz(3) | {
        name: np.linspace(0, 1, 9, dtype=np.float32) for name in ("red", "green", "blue")
    }
    s = read_surfel_ply(write_vertices(tmp_path / "f.ply", cols))
    np.testing.assert_array_equal(s.color[:, 1], np.linspace(0, 1, 9, dtype=np.float32))
    np.testing.assert_array_equal(s.alpha, 1.0)


def test_missing_colour_is_grey_and_missing_normals_radii_are_estimated(tmp_path: Path):
    s = read_surfel_ply(write_vertices(tmp_path / "g.ply", grid_xyz()))
    np.testing.assert_array_equal(s.color, np.float32(0.8))
    np.testing.assert_allclose(np.abs(s.normal[:, 2]), 1.0, atol=1e-6)
    assert np.all(s.normal[:, 2] > 0) or np.all(s.normal[:, 2] < 0)
    np.testing.assert_allclose(np.median(s.radius), 0.1, rtol=0.15)


def test_normals_are_normalised(tmp_path: Path):
    cols = grid_xyz(3) | {"nx": np.full(9, 3.0), "ny": np.zeros(9), "nz": np.full(9, 4.0)}
    s = read_surfel_ply(write_vertices(tmp_path / "n.ply", cols))
    np.testing.assert_allclose(s.normal, np.tile([0.6, 0.0, 0.8], (9, 1)), atol=1e-7)


def test_zero_radius_gets_the_estimated_radius(tmp_path: Path):
    cols = grid_xyz()
    radius = np.full(100, 0.5, np.float32)
    radius[[3, 40]] = 0.0
    s = read_surfel_ply(write_vertices(tmp_path / "r.ply", cols | {"radius": radius}))
    xyz = np.c_[cols["x"], cols["y"], cols["z"]]
    np.testing.assert_allclose(s.radius[[3, 40]], estimate_radii(xyz)[[3, 40]], rtol=1e-6)
    assert np.all(s.radius[radius > 0] == 0.5)


def test_empty_vertex_element_gives_empty_surfels(tmp_path: Path):
    cols = {name: np.zeros(0, np.float32) for name in ("x", "y", "z")}
    s = read_surfel_ply(write_vertices(tmp_path / "e.ply", cols))
    assert len(s) == 0 and s.area.shape == (0,)


@pytest.mark.parametrize("count", [1, 2])
def test_one_or_two_points_load(tmp_path: Path, count: int):
    cols = {name: np.arange(count, dtype=np.float32) for name in ("x", "y", "z")}
    path = write_vertices(tmp_path / "t.ply", cols)
    if count == 1:  # no spacing to measure: radius 1, said in a warning
        with pytest.warns(DofsplatWarning, match="a single point"):
            s = read_surfel_ply(path)
    else:
        s = read_surfel_ply(path)
    assert len(s) == count and np.all(s.radius > 0) and np.all(s.area > 0)


# --- bad rows --------------------------------------------------------------------------------


def _bad(name: str, value, dtype=np.float32, n: int = 6) -> dict:
    cols = {"x": np.arange(n, dtype=np.float32), "y": np.zeros(n, np.float32)}
    cols |= {"z": np.zeros(n, np.float32)}
    defaults = {"nx": 0.0, "ny": 0.0, "nz": 1.0, "red": 0.5, "green": 0.5, "blue": 0.5}
    group = {"nx": "n", "ny": "n", "nz": "n", "red": "c", "green": "c", "blue": "c"}
    for other, default in defaults.items():
        if group[other] == group.get(name):
            cols[other] = np.full(n, default, np.float32)
    cols[name] = np.asarray(cols.get(name, np.ones(n)), dtype).copy()
    cols[name][3] = value
    return cols


BAD_ROWS = [
    ("y", np.nan, np.float32, "y"),
    ("z", np.inf, np.float64, "z"),
    ("nx", np.nan, np.float32, "nx"),
    ("nz", 0.0, np.float32, "nx ny nz"),  # zero-length normal (nx = ny = 0 too)
    ("radius", -0.1, np.float32, "radius"),
    ("radius", np.inf, np.float32, "radius"),
    ("radius", np.nan, np.float32, "radius"),
    ("red", 1.5, np.float32, "red"),
    ("green", np.nan, np.float32, "green"),
    ("blue", -0.01, np.float64, "blue"),
    ("red", 300, np.uint16, "red"),
    ("alpha", 1.01, np.float32, "alpha"),
    ("alpha", np.nan, np.float32, "alpha"),
    ("area", -1.0, np.float32, "area"),
]


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize(("name", "value", "dtype", "field"), BAD_ROWS)
def test_bad_row_names_file_row_and_field(tmp_path: Path, name, value, dtype, field, binary):
    path = write_vertices(tmp_path / "bad.ply", _bad(name, value, dtype), text=not binary)
    with pytest.raises(DofsplatError) as err:
        read_surfel_ply(path)
    message = str(err.value)
    assert str(path) in message and "row 3" in message and f"'{field}'" in message, message
    assert "\n" not in message


def test_the_first_bad_row_is_reported(tmp_path: Path):
    cols = _bad("y", np.nan) | {"radius": np.ones(6, np.float32)}
    cols["radius"][1] = -1.0
    cols["y"][5] = np.inf
    with pytest.raises(DofsplatError, match=r"row 1, field 'radius'"):
        read_surfel_ply(write_vertices(tmp_path / "b.ply", cols))


# --- bad files -------------------------------------------------------------------------------


def assert_one_line_error(path: Path, *fragments: str) -> None:
    with pytest.raises(DofsplatError) as err:
        read_surfel_ply(path)
    message = str(err.value)
    assert str(path) in message and "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, message


@pytest.mark.parametrize("cut", [1, 13, 500])
def test_truncated_binary_file(tmp_path: Path, cut: int):
    path = tmp_path / "t.ply"
    write_surfel_ply(path, random_surfels(40, 0))
    data = path.read_bytes()
    path.write_bytes(data[:-cut])
    assert_one_line_error(path, "not a readable PLY")


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"hello world\n",
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n",
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\nabc\n",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty zz x\nend_header\n",
        bytes(range(256)) * 4,
    ],
)
def test_malformed_file(tmp_path: Path, content: bytes):
    path = tmp_path / "m.ply"
    path.write_bytes(content)
    assert_one_line_error(path, "not a readable PLY")


def test_missing_file_and_directory(tmp_path: Path):
    assert_one_line_error(tmp_path / "absent.ply", "no such file")
    assert_one_line_error(tmp_path, "directory")


@pytest.mark.parametrize("element", ["face", "tristrips"])
def test_mesh_is_refused(tmp_path: Path, element: str):
    prop = "vertex_indices"
    faces = np.empty(1, dtype=[(prop, object)])
    faces[prop][0] = np.array([0, 1, 2], np.int32)
    el = PlyElement.describe(faces, element, val_types={prop: "i4"})
    path = write_vertices(tmp_path / "mesh.ply", grid_xyz(2), extra=[el])
    assert_one_line_error(path, "mesh", element)


def test_missing_vertex_element_or_coordinate(tmp_path: Path):
    other = np.zeros(3, dtype=[("x", "f4")])
    path = tmp_path / "nov.ply"
    PlyData([PlyElement.describe(other, "point")]).write(str(path))
    assert_one_line_error(path, "'vertex'")
    cols = grid_xyz(2)
    del cols["z"]
    assert_one_line_error(write_vertices(tmp_path / "noz.ply", cols), "'z'")


def test_partial_normal_group_names_the_missing_field(tmp_path: Path):
    cols = grid_xyz(3) | {"nx": np.zeros(9, np.float32), "ny": np.ones(9, np.float32)}
    assert_one_line_error(write_vertices(tmp_path / "pn.ply", cols), "'nz'")


def test_list_property_for_a_coordinate_is_refused(tmp_path: Path):
    data = np.empty(2, dtype=[("x", object), ("y", "f4"), ("z", "f4")])
    data["x"][0], data["x"][1] = np.array([1.0], "f4"), np.array([2.0], "f4")
    path = tmp_path / "list.ply"
    PlyData([PlyElement.describe(data, "vertex", val_types={"x": "f4"})]).write(str(path))
    assert_one_line_error(path, "'x'", "list")
