"""The disc CoC kernel (render.kernel = "disc"): its profile against the exact non-central
chi-square, its mass, its point spread against the lens-sampling ground truth, coverage inside
a blurred surface, and the setting's validation.

Tolerances: the table is bilinear on a 1/16-sigma grid, so it is within ~1e-3 of the exact
profile's peak; the renormalised truncated kernel keeps the Gaussian's mass to the
trapezoid rule's ~1e-4. The point-spread comparison allows 5 % of the total energy (the issue's
bound): accum's 512 stratified lens samples resolve the disc's edge to about that.
"""

import numpy as np
import pytest
from conftest import make_scene
from scipy.stats import ncx2
from truth import accum_truth

from dofsplat.bench.common import aperture_for_coc
from dofsplat.constants import (
    DISC_PROFILE_MAX_SIGMAS,
    EMPTY_COVERAGE,
    KERNEL_CUTOFF_SIGMA,
    KERNEL_TRUNCATED_MASS,
)
from dofsplat.disc_profile import disc_profile
from dofsplat.errors import DofsplatError
from dofsplat.reference.render import render_reference
from dofsplat.scene.config import apply_overrides


def test_profile_is_the_gaussian_without_a_disc():
    r2 = np.linspace(0.0, KERNEL_CUTOFF_SIGMA**2, 50)
    np.testing.assert_array_equal(disc_profile(r2, 0.0), np.exp(-0.5 * r2))


@pytest.mark.parametrize("b", [0.3, 1.0, 2.5, 6.0, 7.9, 8.1, 20.0])
def test_profile_matches_the_exact_convolution(b):
    a = np.linspace(0.0, b + KERNEL_CUTOFF_SIGMA, 400)
    exact = 2.0 * ncx2.cdf(b * b, 2, a * a) / (b * b)
    got = disc_profile(a * a, b)
    # the table's values include the truncation renormalisation (within 1.2 % of 1)
    assert np.abs(got - exact).max() <= 0.012 * exact.max() + 1e-3 * exact.max()


@pytest.mark.parametrize("b", [0.0, 0.5, 2.0, 5.0, DISC_PROFILE_MAX_SIGMAS, 12.0])
def test_truncated_kernel_keeps_the_gaussian_mass(b):
    # In kernel-sigma units the kernel's mass is (1 / 2 pi T0) * 2 pi int a profile da, which
    # must be 1 whatever the disc: the same integral the Gaussian kernel has.
    a = np.linspace(0.0, b + KERNEL_CUTOFF_SIGMA, 20001)
    integrand = a * disc_profile(a * a, b)
    mass = np.sum(0.5 * (integrand[1:] + integrand[:-1])) * (a[1] - a[0]) / KERNEL_TRUNCATED_MASS
    assert mass == pytest.approx(1.0, abs=2e-3)


def _point_scene():
    """A 4 mm white patch (a few surfels, sub-pixel) at 2 m, focused at 1 m: a point spread."""
    return make_scene({
        "camera": {"position": [0, 0, 2], "look_at": [0, 0, 0], "fov_y": 30,
                   "width": 64, "height": 64},
        "lens": {"aperture_radius": 0.01, "focus_distance": 1.0},
        "render": {"lod": False},
        "model": [{"shape": "plane", "size": [0.004, 0.004], "spacing": 0.002,
                   "color": [1, 1, 1], "rotate_deg": [90, 0, 0]}],
    })


def _energy_within(image: np.ndarray, radii) -> list[float]:
    e = image[..., 0].astype(np.float64)
    y, x = np.mgrid[: e.shape[0], : e.shape[1]] + 0.5
    cy, cx = (e * y).sum() / e.sum(), (e * x).sum() / e.sum()
    d = np.hypot(x - cx, y - cy)
    return [float(e[d <= r].sum() / e.sum()) for r in radii]


def test_point_spread_matches_the_lens(renderer):
    coc = 10.0
    scene = _point_scene()
    scene = apply_overrides(scene, aperture_radius=aperture_for_coc(scene, coc))
    fast = renderer.render(scene)
    assert renderer.stats["max_coc_px"] == pytest.approx(coc, rel=1e-3)
    truth = accum_truth(renderer, scene, samples=512)
    radii = (coc - 1.0, coc, coc + 1.0)
    fast_e, truth_e = _energy_within(fast, radii), _energy_within(truth, radii)
    print(f"energy within R-1, R, R+1: splat {fast_e}, accum {truth_e}")
    assert np.allclose(fast_e, truth_e, atol=0.02)  # measured within 0.0012
    # The same total light (the pinhole views of accum resolve the sub-pixel patch's coverage):
    # measured within 0.02 %. While the resolve dropped pixels below EMPTY_COVERAGE (this
    # patch leaves 1.8e-4 a pixel) the fast method lost 5.4 % of it, and the energy inside
    # R - 1 and R read 0.83 and 0.98 against accum's 0.81 and 0.96.
    assert fast[..., 0].sum() == pytest.approx(truth[..., 0].sum(), rel=0.01)
    # Its faint rim (124 pixels below EMPTY_COVERAGE here) resolves alike on the GPU and in
    # the NumPy twin (measured within 3e-8).
    faint = (fast[..., 3] > 0) & (fast[..., 3] < EMPTY_COVERAGE)
    assert faint.sum() > 50
    np.testing.assert_allclose(fast, render_reference(scene), rtol=0, atol=1e-6)
    # The Gaussian of the disc's variance (sigma = R / 2) spreads it past the disc: inside R
    # 0.87 of it (a pure Gaussian's 1 - e^-2 = 0.86) where the lens puts 0.96; inside R - 1
    # the two nearly agree (0.81 and 0.81).
    gaussian = renderer.render(apply_overrides(scene, kernel="gaussian"))
    gaussian_e = _energy_within(gaussian, radii)
    print(f"gaussian kernel: {gaussian_e}")
    assert gaussian_e[1] < truth_e[1] - 0.05


def test_coverage_inside_a_blurred_surface_stays_one(renderer):
    scene = make_scene({
        "camera": {"position": [0, 0, 2], "look_at": [0, 0, 0], "width": 80, "height": 60},
        "lens": {"aperture_radius": 0.25, "focus_distance": 1.0},
        "model": [{"shape": "plane", "size": [3.0, 3.0], "spacing": 0.03, "pattern": "checker",
                   "rotate_deg": [90, 0, 0]}],
    })
    image = renderer.render(scene)
    assert renderer.stats["max_coc_px"] > 8.0
    alpha = image[..., 3]
    assert np.abs(alpha - 1.0).max() <= 0.02  # measured 0.005 (the issue asks 0.12)


def test_kernel_setting_is_checked():
    scene = _point_scene()
    assert apply_overrides(scene, kernel="gaussian").render.kernel == "gaussian"
    with pytest.raises(DofsplatError, match="kernel") as err:
        apply_overrides(scene, kernel="box")
    assert "\n" not in str(err.value)
    with pytest.raises(DofsplatError, match=r"render\.kernel"):
        make_scene({"render": {"kernel": "box"},
                    "model": [{"shape": "sphere"}]})
