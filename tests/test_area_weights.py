"""Area weights: the weighted kernels must be a partition of unity on the surface (DESIGN §3).

The ripple of Σ_k A_k Ĝ_k between the centres is what shows up on screen as coverage noise
inside a surface, so it is measured on jittered and on quasi-uniform samples.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dofsplat.constants import KERNEL_TRUNCATED_MASS, SIGMA_PER_RADIUS
from dofsplat.surfels.area import area_weights, kernel_sum_at_centres, reconstruct_kernel_sum
from dofsplat.surfels.estimate import estimate_normals, estimate_radii

SPACING = 0.02


def jittered_plane(n: int = 60, spacing: float = SPACING, jitter: float = 0.3, seed: int = 0):
    """An n x n grid in the xz plane (normal +y) with offsets uniform in ±jitter·spacing/2 (the
    procedural shapes' convention: jitter 0.3 moves samples by up to 0.15 spacing)."""
    rng = np.random.default_rng(seed)
    uv = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2).astype(float)
    uv += rng.uniform(-0.5, 0.5, uv.shape) * jitter
    uv *= spacing
    return np.c_[uv[:, 0], np.zeros(len(uv)), uv[:, 1]]


def fibonacci_sphere(n: int, radius: float = 1.0, centre=(0.3, -0.2, 0.5)) -> np.ndarray:
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = math.pi * (1.0 + math.sqrt(5.0)) * i
    unit = np.c_[np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    return np.asarray(centre) + radius * unit


def ripple(sums: np.ndarray) -> tuple[float, float, float]:
    return float(sums.mean()), float(np.percentile(sums, 1)), float(np.percentile(sums, 99))


def test_plane_ripple_is_a_few_percent():
    """Measured (jitter seeds 0-4): mean 1.001-1.002, 1st percentile 0.951-0.955, 99th
    1.039-1.045. Bounds: mean within 2 %, percentiles within ±6 %, which leaves ~1 % of margin
    for other seeds. (Offsets of ±0.3 spacing instead of ±0.15 give 0.88 at the 1st percentile:
    see RADIUS_PER_SPACING.)"""
    p = jittered_plane()
    n = estimate_normals(p)
    r = estimate_radii(p)
    a = area_weights(p, n, r)
    rng = np.random.default_rng(1)
    margin = 2.0 * float(np.median(r))
    lo, hi = margin, 59 * SPACING - margin
    q = np.c_[rng.uniform(lo, hi, 2000), np.zeros(2000), rng.uniform(lo, hi, 2000)]
    mean, p1, p99 = ripple(reconstruct_kernel_sum(q, p, n, r, a))
    assert abs(mean - 1.0) < 0.02, mean
    assert p1 > 0.94 and p99 < 1.06, (p1, p99)


def test_sphere_ripple_is_a_few_percent():
    """Fibonacci samples are nearly uniform: measured mean 1.0043, percentiles 0.992/1.014
    (2000 and 8000 samples: 1.002 / 0.991 / 1.011 and 1.004 / 0.992 / 1.015)."""
    p = fibonacci_sphere(4000)
    n = estimate_normals(p)
    r = estimate_radii(p)
    a = area_weights(p, n, r)
    rng = np.random.default_rng(2)
    q = rng.normal(size=(2000, 3))
    q = np.asarray((0.3, -0.2, 0.5)) + q / np.linalg.norm(q, axis=1, keepdims=True)
    mean, p1, p99 = ripple(reconstruct_kernel_sum(q, p, n, r, a))
    assert abs(mean - 1.0) < 0.02, mean
    assert p1 > 0.94 and p99 < 1.06, (p1, p99)


def test_sphere_weights_sum_to_its_area():
    """A closed surface has no boundary: a partition of unity has Σ A = surface area."""
    p = fibonacci_sphere(3000, radius=0.5)
    a = area_weights(p, estimate_normals(p), estimate_radii(p))
    np.testing.assert_allclose(a.sum(), 4 * math.pi * 0.25, rtol=0.02)


def test_centre_sums_converge_to_one_inside():
    p = jittered_plane(40)
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    r = estimate_radii(p)
    a = area_weights(p, n, r)
    s = kernel_sum_at_centres(p, n, r, a)
    inner = np.all((p[:, [0, 2]] > 4 * SPACING) & (p[:, [0, 2]] < 35 * SPACING), axis=1)
    assert np.all(np.abs(s[inner] - 1.0) < 0.05), (s[inner].min(), s[inner].max())
    np.testing.assert_allclose(np.median(a[inner]), SPACING**2, rtol=0.05)


def _coverage_along(a: np.ndarray, p: np.ndarray, n: np.ndarray, r: np.ndarray,
                    x_spacings: float) -> float:
    """Mean kernel sum along the line x = x_spacings spacings of the plane's grid (which runs
    0 .. 59 spacings; its true edge is at -1/2), away from the corners."""
    z = np.linspace(15, 45, 300) * SPACING
    q = np.c_[np.full(len(z), x_spacings * SPACING), np.zeros(len(z)), z]
    return float(reconstruct_kernel_sum(q, p, n, r, a).mean())


def test_open_border_keeps_its_edge_and_area():
    """An open surface (a scan's edge): its border surfels and the band inside them take their
    inner neighbours' weight, so the coverage falls to about 1/2 on the true edge, half a
    spacing beyond the last samples, does not overshoot inside it, and the weights sum to the
    area. Measured: 0.41 on the edge, at most 1.02 from one spacing inside on, the border row
    0.95 of the inner weight, the total 0.994 of the area; without the band 0.44, 1.04, 1.02 and
    1.001; with the border surfels driven to a centre sum of 1 like the rest
    (``borders=False``) 0.80, -, 2.12 and 1.046."""
    p = jittered_plane()
    n = estimate_normals(p)
    r = estimate_radii(p)
    a = area_weights(p, n, r)
    assert abs(_coverage_along(a, p, n, r, -0.5) - 0.5) < 0.1
    assert max(_coverage_along(a, p, n, r, x) for x in (1.0, 1.5, 2.0, 3.0)) < 1.03
    edge_row = p[:, 0] < 0.5 * SPACING
    inner = np.all((p[:, [0, 2]] > 5 * SPACING) & (p[:, [0, 2]] < 54 * SPACING), axis=1)
    assert abs(a[edge_row].mean() / a[inner].mean() - 1.0) < 0.1
    np.testing.assert_allclose(a.sum(), (60 * SPACING) ** 2, rtol=0.01)
    unruled = area_weights(p, n, r, borders=False)
    assert _coverage_along(unruled, p, n, r, -0.5) > 0.7  # the dilated edge this rule removes


def test_truncated_kernel_integrates_to_one():
    """Ĝ is renormalised by the mass inside its cutoff: one surfel of area 1 integrates to 1."""
    r = 0.1
    step = r / 40
    g = np.arange(-0.3, 0.3 + step / 2, step)
    x, z = np.meshgrid(g, g)
    q = np.c_[x.ravel(), np.zeros(x.size), z.ravel()]
    s = reconstruct_kernel_sum(q, np.zeros((1, 3)), [[0.0, 1.0, 0.0]], [r], [1.0])
    np.testing.assert_allclose(s.sum() * step * step, 1.0, rtol=2e-3)


def test_isolated_surfels_get_their_disc_area():
    p = np.array([[0.0, 0, 0], [10.0, 0, 0], [0, 10.0, 0]])
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    r = np.array([0.1, 0.2, 0.3])
    a = area_weights(p, n, r)
    assert np.all(np.isfinite(a)) and np.all(a > 0)
    expected = 2 * math.pi * (SIGMA_PER_RADIUS * r) ** 2 * KERNEL_TRUNCATED_MASS
    np.testing.assert_allclose(a, expected, rtol=1e-5)


def test_zero_radius_and_tiny_sets_stay_finite_and_positive():
    p = jittered_plane(10)
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    r = np.full(len(p), SPACING)
    r[5] = 0.0
    a = area_weights(p, n, r)
    assert np.all(np.isfinite(a)) and np.all(a > 0)
    for count in (0, 1, 2):
        a = area_weights(p[:count], n[:count], r[:count] + 0.01)
        assert a.shape == (count,) and np.all(np.isfinite(a)) and np.all(a > 0)


def test_other_side_of_a_thin_plate_does_not_count():
    """A plate sampled on both faces, 0.3 spacing thick: each face is its own partition of unity
    (the same-side test), so the weights match a single face's."""
    top = jittered_plane(30)
    bottom = top + np.array([0.0, -0.3 * SPACING, 0.0])
    p = np.concatenate([top, bottom])
    n = np.concatenate([np.tile([0.0, 1.0, 0.0], (900, 1)), np.tile([0.0, -1.0, 0.0], (900, 1))])
    r = np.full(len(p), SPACING)
    both = area_weights(p, n, r)
    alone = area_weights(top, n[:900], r[:900])
    np.testing.assert_allclose(both[:900], alone, rtol=1e-5)


def test_parallel_sheets_apart_do_not_count():
    """Two sheets facing the same way, 2 radii apart: the normal-distance cut keeps them apart."""
    top = jittered_plane(30)
    p = np.concatenate([top, top + np.array([0.0, 2 * SPACING, 0.0])])
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    r = np.full(len(p), SPACING)
    both = area_weights(p, n, r)
    alone = area_weights(top, n[:900], r[:900])
    np.testing.assert_allclose(both[:900], alone, rtol=1e-5)


@settings(max_examples=10, deadline=None)
@given(scale=st.floats(1e-3, 1e3), seed=st.integers(0, 2**16))
def test_weights_scale_with_area(scale: float, seed: int):
    p = jittered_plane(12, seed=seed)
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    r = estimate_radii(p)
    a = area_weights(p, n, r)
    np.testing.assert_allclose(area_weights(p * scale, n, r * scale), a * scale**2, rtol=1e-4)


@pytest.mark.parametrize("count", [0, 1])
def test_reconstruct_handles_empty_inputs(count: int):
    out = reconstruct_kernel_sum(np.zeros((count, 3)), np.zeros((0, 3)), np.zeros((0, 3)), [], [])
    assert out.shape == (count,) and np.all(out == 0)
