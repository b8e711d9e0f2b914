"""Procedural shapes: counts, geometry, radii, area weights, checker colours, determinism."""

import math

import numpy as np
import pytest

from dofsplat.surfels import shapes
from dofsplat.surfels.area import reconstruct_kernel_sum

RED = (0.9, 0.1, 0.1)
BLUE = (0.1, 0.1, 0.9)


def _assert_common(s, spacing: float) -> None:
    """What every shape promises: unit normals, radius = spacing, finite positive weights."""
    assert len(s) > 0
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(s.radius, spacing, rtol=1e-6)
    assert s.area is not None and s.area.shape == (len(s),)
    assert np.all(np.isfinite(s.area)) and np.all(s.area > 0)
    np.testing.assert_array_equal(s.alpha, 1.0)
    assert np.all(np.isfinite(s.position))


def _colour_mask(s, color) -> np.ndarray:
    return np.all(np.isclose(s.color, np.asarray(color, np.float32)), axis=1)


# --- plane ----------------------------------------------------------------------------------


def test_plane_geometry_count_and_normals():
    s = shapes.plane(size=(2.0, 1.0), spacing=0.04, seed=3)
    _assert_common(s, 0.04)
    assert len(s) == math.ceil(2.0 / 0.04) * math.ceil(1.0 / 0.04)
    np.testing.assert_array_equal(s.position[:, 1], 0.0)
    assert np.all(np.abs(s.position[:, 0]) <= 1.0) and np.all(np.abs(s.position[:, 2]) <= 0.5)
    np.testing.assert_allclose(s.position.mean(axis=0), 0.0, atol=0.01)
    np.testing.assert_array_equal(s.normal, np.tile([0.0, 1.0, 0.0], (len(s), 1)))


def test_plane_grid_step_never_exceeds_spacing():
    """ceil() grid: a size that is not a multiple of the spacing still has no holes."""
    s = shapes.plane(size=(1.0, 1.0), spacing=0.3, jitter=0.0)
    xs = np.unique(np.round(s.position[:, 0], 9))
    assert len(xs) == 4 and np.all(np.diff(xs) <= 0.3)


def test_plane_interior_area_weights_are_the_cell_area():
    """A partition of unity on a regular-ish grid: each interior weight ≈ the cell area."""
    spacing = 0.05
    s = shapes.plane(size=(2.0, 2.0), spacing=spacing)
    interior = np.all(np.abs(s.position[:, [0, 2]]) < 0.7, axis=1)
    np.testing.assert_allclose(np.median(s.area[interior]), spacing**2, rtol=0.05)


def test_plane_weights_sum_to_its_area_and_its_coverage_halves_on_the_edge():
    """The border's weights come from the grid continued past it (shapes._ghost_ring): the
    weights add up to the plane's area (measured 0.998; without the ghost samples 1.065) and
    the coverage across a border falls through 1/2 on the edge (measured 0.04 spacing inside;
    without them 0.28 spacing outside)."""
    spacing = 0.05
    s = shapes.plane(size=(1.0, 0.6), spacing=spacing)
    assert s.area.sum() == pytest.approx(0.6, rel=0.01)
    x = np.linspace(0.4, 0.6, 201)
    profile = np.mean([reconstruct_kernel_sum(np.c_[x, 0 * x, 0 * x + z], s.position, s.normal,
                                              s.radius, s.area)
                       for z in np.linspace(-0.2, 0.2, 21)], axis=0)
    half = x[np.argmax(profile < 0.5)]
    assert abs(half - 0.5) < 0.1 * spacing


def test_plane_checker_colours_follow_parity():
    s = shapes.plane(size=(2.0, 2.0), spacing=0.05, pattern="checker", color=RED,
                     color2=BLUE, pattern_scale=0.25)
    odd = (np.floor(s.position[:, 0] / 0.25) + np.floor(s.position[:, 2] / 0.25)) % 2 == 1
    assert np.all(_colour_mask(s, BLUE) == odd)
    assert np.all(_colour_mask(s, RED) == ~odd)
    assert 0.4 < odd.mean() < 0.6


def test_plane_without_pattern_is_one_colour():
    s = shapes.plane(size=(1.0, 1.0), spacing=0.05, color=RED, color2=BLUE)
    assert np.all(_colour_mask(s, RED))


def test_plane_is_deterministic_and_seeded():
    a = shapes.plane(size=(1.0, 1.0), spacing=0.05, seed=7)
    b = shapes.plane(size=(1.0, 1.0), spacing=0.05, seed=7)
    c = shapes.plane(size=(1.0, 1.0), spacing=0.05, seed=8)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.area, b.area)
    assert not np.array_equal(a.position, c.position)


def test_plane_jitter_stays_within_its_bound():
    s = shapes.plane(size=(1.0, 1.0), spacing=0.1, jitter=0.3, seed=1)
    cell = (s.position[:, 0] + 0.5) / 0.1 - 0.5  # grid index + offset in steps
    assert np.all(np.abs(cell - np.round(cell)) <= 0.15 + 1e-9)
    assert np.abs(cell - np.round(cell)).max() > 0.05  # jitter does happen


# --- sphere ---------------------------------------------------------------------------------


def test_sphere_count_geometry_and_outward_normals():
    r, spacing = 0.4, 0.02
    s = shapes.sphere(radius=r, spacing=spacing)
    _assert_common(s, spacing)
    assert len(s) == round(4 * math.pi * r * r / spacing**2)
    np.testing.assert_allclose(np.linalg.norm(s.position, axis=1), r, rtol=1e-9)
    np.testing.assert_allclose(s.normal, s.position / r, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", s.normal, s.position) > 0)
    np.testing.assert_allclose(s.position.mean(axis=0), 0.0, atol=0.01 * r)


def test_sphere_area_weights_sum_to_the_surface_area():
    """A closed surface has no boundary spill: Σ A ≈ 4 pi r^2 for a partition of unity."""
    s = shapes.sphere(radius=0.5, spacing=0.03)
    np.testing.assert_allclose(s.area.sum(), 4 * math.pi * 0.25, rtol=0.05)


def test_sphere_checker_uses_longitude_and_latitude():
    scale = math.pi / 4
    s = shapes.sphere(radius=1.0, spacing=0.05, pattern="checker", color=RED, color2=BLUE,
                      pattern_scale=scale)
    lon = np.arctan2(s.position[:, 2], s.position[:, 0])
    lat = np.arcsin(np.clip(s.position[:, 1], -1, 1))
    odd = (np.floor(lon / scale) + np.floor(lat / scale)) % 2 == 1
    assert np.all(_colour_mask(s, BLUE) == odd)
    assert 0.4 < odd.mean() < 0.6


def test_sphere_is_deterministic():
    a, b = shapes.sphere(radius=0.3, spacing=0.03), shapes.sphere(radius=0.3, spacing=0.03)
    np.testing.assert_array_equal(a.position, b.position)


# --- box ------------------------------------------------------------------------------------


def test_box_faces_counts_and_outward_normals():
    size, spacing = (0.6, 0.4, 0.2), 0.02
    s = shapes.box(size=size, spacing=spacing)
    _assert_common(s, spacing)
    n = [math.ceil(x / spacing) for x in size]
    assert len(s) == 2 * (n[1] * n[2] + n[0] * n[2] + n[0] * n[1])
    half = np.asarray(size) / 2
    axis = np.argmax(np.abs(s.normal), axis=1)
    rows = np.arange(len(s))
    # every normal is a unit axis vector ...
    np.testing.assert_array_equal(np.abs(s.normal[rows, axis]), 1.0)
    # ... on the face it points out of
    np.testing.assert_allclose(s.position[rows, axis], s.normal[rows, axis] * half[axis])
    assert np.all(np.abs(s.position) <= half + 1e-12)
    for a in range(3):  # all six faces present
        for sign in (1, -1):
            assert np.any(s.normal[:, a] == sign)


def test_box_checker_is_a_solid_3d_checker():
    s = shapes.box(size=(1.0, 1.0, 1.0), spacing=0.04, pattern="checker", color=RED,
                   color2=BLUE, pattern_scale=0.3)
    odd = np.floor(s.position / 0.3).sum(axis=1) % 2 == 1
    assert np.all(_colour_mask(s, BLUE) == odd)
    assert 0.3 < odd.mean() < 0.7


# --- defaults and errors ----------------------------------------------------------------------


@pytest.mark.parametrize("make", [
    lambda: shapes.plane(size=(3.0, 1.0)),
    lambda: shapes.sphere(radius=2.0),
    lambda: shapes.box(size=(1.0, 2.0, 0.5)),
])
def test_default_spacing_gives_about_the_default_count(make):
    n = len(make())
    assert 0.9 * shapes.DEFAULT_SHAPE_SURFELS < n < 1.15 * shapes.DEFAULT_SHAPE_SURFELS


@pytest.mark.parametrize("call", [
    lambda: shapes.plane(size=(1.0, 1.0), spacing=0.0),
    lambda: shapes.plane(size=(1.0, -1.0)),
    lambda: shapes.plane(size=(1.0, 1.0, 1.0)),
    lambda: shapes.plane(size=(1.0, 1.0), spacing=1e-5),  # 1e10 surfels: refused, not built
    lambda: shapes.plane(size=(1.0, 1.0), jitter=2.0),
    lambda: shapes.plane(size=(1.0, 1.0), pattern="stripes"),
    lambda: shapes.plane(size=(1.0, 1.0), pattern="checker", pattern_scale=0.0),
    lambda: shapes.sphere(radius=0.0),
    lambda: shapes.sphere(radius=float("nan")),
    lambda: shapes.box(size=(1.0, 1.0)),
    lambda: shapes.make_shape("cone"),
])
def test_bad_parameters_raise_value_error(call):
    with pytest.raises(ValueError):
        call()


def test_make_shape_dispatches_by_name():
    s = shapes.make_shape("sphere", radius=0.2, spacing=0.02)
    np.testing.assert_allclose(np.linalg.norm(s.position, axis=1), 0.2)
    assert set(shapes.SHAPES) == {"plane", "sphere", "box"}
