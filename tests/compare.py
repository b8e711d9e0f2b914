"""GPU-vs-reference image comparison with an explicit silhouette band (issue 14).

The GPU (float32) and the NumPy twin (float64) run the same maths, so they agree tightly
everywhere but where a discrete decision can fall the other way: a fragment whose pixel centre
sits exactly on a splat's cutoff or on a layer bound (a tie in depth). Those ties live at
silhouettes: where a layer's coverage or depth jumps. So a comparison is

* **tight outside the band**: every pixel farther than ``k`` px from a coverage or depth
  discontinuity of the reference's own buffers agrees to ``tol`` (no "99 % of pixels" slack);
* **looser inside it**: every band pixel agrees to the stated ``band_tol`` (and, where asked, at
  most ``max_band_outliers`` band pixels exceed ``tol``);

and the band itself may cover at most ``max_band_fraction`` of the image (default half: these
test views are small, so their silhouettes are a large part of them), so that it cannot
swallow the comparison. A failure names the worst pixels, in and out of the band.

Cutoff ties can also fall inside a surface, far from any silhouette; each changes a pixel's
sums by at most one fragment on the cutoff (:func:`cutoff_fragment_weight`), so a comparison
may allow a stated, small number of such pixels outside the band (``ties``, ``tie_tol``).

API::

    band = silhouette_band(coverages, depths, k=1)     # from per-layer buffers (GL orientation)
    band = view_band(reference_view, k=1)              # a ReferenceView's layers
    band = view_band(first_view(scene), k=1, flip=True)  # a render's (rows top to bottom)
    err = assert_images_match(got, expected, band, tol=1e-4, band_tol=0.1,
                              ties=3, tie_tol=cutoff_fragment_weight(view.screen), what="...")
"""

from collections.abc import Sequence

import numpy as np
from scipy.ndimage import binary_dilation

from dofsplat.constants import EMPTY_COVERAGE, KERNEL_CUTOFF_SIGMA

#: A step in a layer's coverage between 4-neighbours larger than this is a discontinuity (a
#: surface's own coverage ripple is a few %; a pinhole silhouette's fringe falls by ~0.3-0.5 a
#: pixel, a blurred one by ~1/(2R) a pixel, which the presence test and the depth test catch).
COVERAGE_STEP = 0.1
#: A relative step in a layer's mean view depth between covered 4-neighbours larger than this
#: is a discontinuity (one surface's depth changes by well under 1 % a pixel at these sizes; a
#: fringe over what lies behind, or two surfaces merged into a layer, change it by far more).
DEPTH_STEP = 0.02


def silhouette_band(coverages: Sequence[np.ndarray], depths: Sequence[np.ndarray] | None = None,
                    *, k: int, coverage_step: float = COVERAGE_STEP,
                    depth_step: float = DEPTH_STEP) -> np.ndarray:
    """Pixels within ``k`` px (Chebyshev) of a discontinuity of any layer: a coverage step over
    ``coverage_step`` between 4-neighbours, a pixel covered beside an empty one, or a relative
    depth step over ``depth_step`` between two covered neighbours. ``coverages``: per layer
    (H, W) coverage; ``depths``: per layer (H, W) mean view depth (ignored where uncovered)."""
    shape = np.shape(coverages[0])
    edge = np.zeros(shape, bool)
    for i, cov in enumerate(coverages):
        cov = np.asarray(cov, np.float64)
        present = cov > EMPTY_COVERAGE
        z = None if depths is None else np.asarray(depths[i], np.float64)
        for axis in (0, 1):
            a = tuple(slice(None, -1) if d == axis else slice(None) for d in range(2))
            b = tuple(slice(1, None) if d == axis else slice(None) for d in range(2))
            jump = (np.abs(cov[a] - cov[b]) > coverage_step) | (present[a] != present[b])
            if z is not None:
                both = present[a] & present[b]
                with np.errstate(invalid="ignore"):
                    step = np.abs(z[a] - z[b]) > depth_step * np.minimum(np.abs(z[a]),
                                                                         np.abs(z[b]))
                jump |= both & step
            edge[a] |= jump
            edge[b] |= jump
    if k > 0:
        edge = binary_dilation(edge, np.ones((2 * k + 1, 2 * k + 1), bool))
    return edge


def layer_coverage_depth(depth_opacity_ranges: Sequence[np.ndarray]):
    """Per layer (coverage, mean view depth) from the (sum rho z, sum rho opacity, sum rho range,
    sum rho) buffers."""
    coverages = [np.asarray(d[..., 3], np.float64) for d in depth_opacity_ranges]
    with np.errstate(invalid="ignore", divide="ignore"):
        depths = [np.where(c > EMPTY_COVERAGE, d[..., 0] / c, np.nan)
                  for d, c in zip(depth_opacity_ranges, coverages, strict=True)]
    return coverages, depths


def view_band(view, *, k: int, flip: bool = False) -> np.ndarray:
    """The silhouette band of a ``dofsplat.reference.ReferenceView`` (k px about the coverage
    and depth discontinuities of its layers), in GL orientation, or rows top to bottom with
    ``flip``. An empty view has no band."""
    if view.depth_opacity_ranges:
        band = silhouette_band(*layer_coverage_depth(view.depth_opacity_ranges), k=k)
    else:
        band = np.zeros(view.image.shape[:2], bool)
    return np.flipud(band) if flip else band


def first_view(scene, method: str = "splat"):
    """The reference's first view of ``scene`` under ``method`` (method postfilter: its pinhole
    view), a ``dofsplat.reference.ReferenceView``: for the band and the tie weight of a whole
    render's comparison."""
    from dofsplat.pipeline import method_views
    from dofsplat.reference import render_view
    from dofsplat.splats import scene_splats

    splat_set = scene_splats(scene)
    return render_view(scene, splat_set, method_views(scene, splat_set.anchor, method, 1)[0])


def cutoff_fragment_weight(screen) -> float:
    """The largest weight one fragment on a splat's Gaussian cutoff can carry (its amplitude
    times exp(-KERNEL_CUTOFF_SIGMA^2 / 2)): what a cutoff tie (a fragment whose pixel centre the
    GPU puts on the other side of the 3-sigma cutoff) adds to or takes from a pixel's sums."""
    amplitude = np.asarray(screen.amplitude)[np.asarray(screen.visible)]
    return float(amplitude.max() * np.exp(-0.5 * KERNEL_CUTOFF_SIGMA**2)) if amplitude.size else 0.0


def assert_images_match(got: np.ndarray, expected: np.ndarray, band: np.ndarray, *, tol: float,
                        band_tol: float, max_band_outliers: int | None = None, ties: int = 0,
                        tie_tol: float = 0.0, max_band_fraction: float = 0.5, what: str = "",
                        worst: int = 5) -> np.ndarray:
    """Compare per pixel the largest absolute channel difference of ``got`` and ``expected``
    ((H, W) or (H, W, C), the same orientation as ``band``):

    * outside ``band``: <= ``tol``, except at most ``ties`` pixels (isolated cutoff ties, which
      can fall anywhere in a surface) that may reach ``tie_tol``;
    * inside ``band``: <= ``band_tol``, and at most ``max_band_outliers`` band pixels above
      ``tol`` (None: no count);
    * the band covers at most ``max_band_fraction`` of the image (so it cannot swallow it).

    Returns the error map. On failure the message gives the band's share and, for each broken
    rule, the count and the ``worst`` pixels (row, column as indexed; got; expected)."""
    got = np.asarray(got, np.float64)
    expected = np.asarray(expected, np.float64)
    band = np.asarray(band, bool)
    prefix = f"{what}: " if what else ""
    assert got.shape == expected.shape, f"{prefix}shapes {got.shape} vs {expected.shape}"
    assert band.shape == got.shape[:2], f"{prefix}band {band.shape} vs image {got.shape}"
    assert np.isfinite(got).all(), f"{prefix}non-finite values at " \
        f"{np.argwhere(~np.isfinite(got))[:worst].tolist()}"
    err = np.abs(got - expected)
    err = err.max(axis=2) if err.ndim == 3 else err
    fraction = float(band.mean())

    def listing(where: np.ndarray, limit: float) -> str:
        e = np.where(where, err, -np.inf)
        order = np.argsort(e, axis=None)[::-1][:worst]
        pixels = [np.unravel_index(i, err.shape) for i in order if e.flat[i] > limit]
        return "; ".join(f"({r}, {c}) err {err[r, c]:.3g}: got {np.round(got[r, c], 5).tolist()}"
                         f" expected {np.round(expected[r, c], 5).tolist()}" for r, c in pixels)

    problems = []
    if fraction > max_band_fraction:
        problems.append(f"the band covers {fraction:.1%} of the pixels (> {max_band_fraction:.0%}):"
                        " the comparison would mean little")
    outside = ~band & (err > tol)
    if outside.sum() > ties or (err[outside] > tie_tol).any():
        problems.append(f"{int(outside.sum())} of {int((~band).sum())} pixels outside the band "
                        f"differ by more than {tol:g} (allowed: {ties} cutoff ties up to "
                        f"{tie_tol:.3g}); worst: {listing(~band, tol)}")
    inside = band & (err > band_tol)
    if inside.any():
        problems.append(f"{int(inside.sum())} of {int(band.sum())} pixels inside the band differ "
                        f"by more than {band_tol:g}; worst: {listing(band, band_tol)}")
    loose = band & (err > tol)
    if max_band_outliers is not None and loose.sum() > max_band_outliers:
        problems.append(f"{int(loose.sum())} pixels inside the band differ by more than {tol:g} "
                        f"(allowed: {max_band_outliers}); worst: {listing(band, tol)}")
    assert not problems, f"{prefix}band {fraction:.1%} of the pixels; " + "\n".join(problems)
    return err
