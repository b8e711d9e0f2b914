"""Normals and radii estimated from bare points: accuracy and consistent orientation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dofsplat.errors import DofsplatWarning
from dofsplat.surfels.estimate import RADIUS_PER_SPACING, estimate_normals, estimate_radii


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unsigned angle between normals (orientation ignored)."""
    cos = np.abs(np.einsum("ij,ij->i", a, b))
    cos /= np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def random_sphere(n: int, radius: float, centre, seed: int = 0) -> np.ndarray:
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return np.asarray(centre) + radius * u / np.linalg.norm(u, axis=1, keepdims=True)


def noisy_plane(n: int = 2500, noise: float = 0.002, seed: int = 0):
    """Points on a tilted plane through (1, 2, 3), with noise 0.2 % of the extent along it."""
    rng = np.random.default_rng(seed)
    rot = Rotation.from_euler("xyz", [30, -20, 50], degrees=True).as_matrix()
    uv = rng.uniform(-0.5, 0.5, (n, 2))
    local = np.c_[uv, rng.normal(0.0, noise, n)]
    return np.asarray([1.0, 2.0, 3.0]) + local @ rot.T, rot[:, 2]


def test_noisy_plane_normals_are_accurate_and_consistent():
    p, true = noisy_plane()
    n = estimate_normals(p)
    assert n.dtype == np.float32 and n.shape == p.shape
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    err = angle_deg(n, np.tile(true, (len(p), 1)))
    assert np.percentile(err, 99) < 5.0, np.percentile(err, 99)
    side = n @ true
    assert np.all(side > 0) or np.all(side < 0)


def test_sphere_normals_point_outward():
    centre = np.array([5.0, -3.0, 2.0])
    p = random_sphere(4000, 0.7, centre)
    n = estimate_normals(p)
    outward = (p - centre) / 0.7
    assert np.percentile(angle_deg(n, outward), 99) < 6.0
    assert np.mean(np.einsum("ij,ij->i", n, outward) > 0) > 0.99


def test_each_component_is_oriented_on_its_own():
    """Two spheres far apart: separate k-NN components, each seeded at its own extreme point."""
    a, b = np.array([0.0, 0.0, 0.0]), np.array([10.0, -4.0, 1.0])
    p = np.concatenate([random_sphere(1500, 1.0, a, 1), random_sphere(1500, 0.5, b, 2)])
    n = estimate_normals(p)
    centres = np.concatenate([np.tile(a, (1500, 1)), np.tile(b, (1500, 1))])
    assert np.mean(np.einsum("ij,ij->i", n, p - centres) > 0) > 0.99


@pytest.mark.parametrize("height", [10.0, -10.0])
def test_viewpoint_orientation(height: float):
    p, true = noisy_plane(800)
    viewpoint = p.mean(axis=0) + height * true
    n = estimate_normals(p, viewpoint=viewpoint)
    assert np.all(np.einsum("ij,ij->i", n, viewpoint - p) > 0)


@settings(max_examples=15, deadline=None)
@given(
    angles=st.tuples(*[st.floats(-180, 180)] * 3),
    offset=st.tuples(*[st.floats(-1e3, 1e3)] * 3),
    seed=st.integers(0, 2**16),
)
def test_plane_normals_follow_any_pose(angles, offset, seed):
    rot = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
    rng = np.random.default_rng(seed)
    local = np.c_[rng.uniform(-1, 1, (300, 2)), np.zeros(300)]
    p = np.asarray(offset) + local @ rot.T
    n = estimate_normals(p)
    assert np.all(angle_deg(n, np.tile(rot[:, 2], (300, 1))) < 1.0)
    side = n @ rot[:, 2]
    assert np.all(side > 0) or np.all(side < 0)


@pytest.mark.parametrize("count", [0, 1, 2])
def test_too_few_points_get_plus_z(count: int):
    n = estimate_normals(np.arange(3 * count, dtype=float).reshape(count, 3))
    assert n.shape == (count, 3)
    np.testing.assert_array_equal(n, np.tile([0.0, 0.0, 1.0], (count, 1)))


def test_fewer_points_than_k_still_fit_a_plane():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.3, 0]])
    n = estimate_normals(p, k=16)
    np.testing.assert_allclose(np.abs(n[:, 2]), 1.0, atol=1e-6)
    assert np.all(n[:, 2] > 0) or np.all(n[:, 2] < 0)


def jittered_grid(n: int, spacing: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    uv = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2).astype(float)
    uv = (uv + rng.uniform(-0.15, 0.15, uv.shape)) * spacing
    return np.c_[uv, np.zeros(len(uv))]


@pytest.mark.parametrize("spacing", [1e-3, 0.05, 20.0])
def test_radius_matches_grid_spacing(spacing: float):
    r = estimate_radii(jittered_grid(50, spacing))
    assert r.dtype == np.float32 and r.shape == (2500,)
    np.testing.assert_allclose(np.median(r) / RADIUS_PER_SPACING, spacing, rtol=0.15)


def test_duplicates_get_the_median_radius():
    p = jittered_grid(20, 0.1)
    p = np.concatenate([p, np.tile(p[:1], (20, 1))])  # 21 copies of point 0
    with pytest.warns(DofsplatWarning, match=r"^scan: 21 of 420 points have 16 or more dup"):
        r = estimate_radii(p, source="scan")
    assert np.all(np.isfinite(r)) and np.all(r > 0)
    np.testing.assert_allclose(r[-1], np.median(r[r != r[-1]]), rtol=0.05)


def test_radii_of_tiny_sets():
    assert estimate_radii(np.zeros((0, 3))).shape == (0,)
    with pytest.warns(DofsplatWarning, match="a single point"):
        np.testing.assert_array_equal(estimate_radii(np.zeros((1, 3))), [1.0])
    r = estimate_radii(np.array([[0.0, 0, 0], [2.0, 0, 0]]))
    assert np.all(np.isfinite(r)) and np.all(r > 0)


def test_coincident_points_get_radius_one_with_a_warning():
    with pytest.warns(DofsplatWarning, match="all 30 points coincide"):
        np.testing.assert_array_equal(estimate_radii(np.ones((30, 3))), np.ones(30))


def test_distinct_points_give_no_warning(recwarn):
    estimate_radii(jittered_grid(10, 0.1))
    assert not [w for w in recwarn if issubclass(w.category, DofsplatWarning)]
