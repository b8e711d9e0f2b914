"""The comparison helper of the GPU-vs-reference tests (tests/compare.py) on made-up images:
its band, its two tolerances, its counted ties, its guard on the band's size, its message."""

import numpy as np
import pytest
from compare import assert_images_match, silhouette_band


def _square(size=20, lo=5, hi=15, depth=2.0):
    """A layer covering a square (coverage 1, depth ``depth``), nothing around it."""
    cov = np.zeros((size, size))
    cov[lo:hi, lo:hi] = 1.0
    return cov, np.where(cov > 0, depth, np.nan)


def test_band_follows_coverage_and_depth_steps():
    cov, z = _square()
    band0 = silhouette_band([cov], [z], k=0)
    assert band0[5, 10] and band0[4, 10] and band0[14, 10] and band0[15, 10]  # both sides
    assert not band0[10, 10] and not band0[0, 0] and not band0[6, 10]
    band1 = silhouette_band([cov], [z], k=1)
    assert band1[6, 10] and band1[3, 10] and not band1[7, 10] and not band1[2, 10]
    # a depth step inside full coverage is a discontinuity too; a smooth ramp is not
    z2 = z.copy()
    z2[:, 10:] = 3.0
    assert silhouette_band([cov], [z2], k=0)[10, 9:11].all()
    ramp = np.where(cov > 0, 2.0 + 0.001 * np.arange(20)[None, :], np.nan)
    assert not silhouette_band([cov], [ramp], k=0)[10, 7:13].any()
    # a small ripple of coverage is not; a layer's own edge in a second layer is
    ripple = cov + 0.03 * (np.indices(cov.shape).sum(0) % 2) * (cov > 0)
    assert not silhouette_band([ripple], None, k=0)[7:13, 7:13].any()
    second, _ = _square(lo=8, hi=12)
    assert silhouette_band([cov, second], None, k=0)[8, 10]


def test_tight_outside_loose_inside_and_the_message():
    cov, z = _square()
    band = silhouette_band([cov], [z], k=1)
    expected = np.zeros((20, 20, 3))
    got = expected.copy()
    got[4, 10] = 0.05  # in the band
    assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1)
    with pytest.raises(AssertionError, match=r"inside the band differ by more than 0.01"):
        assert_images_match(got, expected, band, tol=1e-4, band_tol=0.01)
    with pytest.raises(AssertionError, match=r"1 pixels inside the band differ by more than "
                                             r"0.0001 \(allowed: 0\)"):
        assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1, max_band_outliers=0)
    got[10, 10, 1] = 2e-4  # outside the band, in the middle of the square
    with pytest.raises(AssertionError) as failure:
        assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1, what="case")
    message = str(failure.value)
    assert message.startswith("case: band ") and "1 of " in message
    assert "(10, 10) err 0.0002: got [0.0, 0.0002, 0.0] expected [0.0, 0.0, 0.0]" in message
    # ... unless it is one of the allowed ties, within the tie bound
    assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1, ties=1, tie_tol=3e-4)
    with pytest.raises(AssertionError, match="allowed: 1 cutoff ties"):
        assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1, ties=1, tie_tol=1e-4)
    got[12, 12] = 2e-4
    with pytest.raises(AssertionError, match="2 of"):
        assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1, ties=1, tie_tol=3e-4)


def test_a_band_that_swallows_the_image_fails():
    cov, z = _square(lo=2, hi=18)
    band = silhouette_band([cov], [z], k=3)
    image = np.zeros((20, 20))
    with pytest.raises(AssertionError, match="the band covers"):
        assert_images_match(image, image, band, tol=0.0, band_tol=0.0)
    assert_images_match(image, image, band, tol=0.0, band_tol=0.0, max_band_fraction=1.0)


def test_non_finite_and_shape_mismatch_fail():
    image = np.zeros((4, 4, 4))
    band = np.zeros((4, 4), bool)
    bad = image.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(AssertionError, match=r"non-finite values at \[\[1, 2, 0\]\]"):
        assert_images_match(bad, image, band, tol=1.0, band_tol=1.0)
    with pytest.raises(AssertionError, match="shapes"):
        assert_images_match(image[:3], image, band, tol=1.0, band_tol=1.0)
