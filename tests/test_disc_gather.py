"""The soft CoC disc of the image-space gathers (dofsplat.disc_gather) and a depth slab's
gather (dofsplat.reference.alpha.slab_blur, twin of AlphaPass's slab passes): a pixel spreads
exactly its energy, whatever its radius, so a gathered surface stays opaque inside."""

import numpy as np
import pytest

from dofsplat.constants import POSTFILTER_MAX_RADIUS_PX, POSTFILTER_MIN_RADIUS_PX
from dofsplat.disc_gather import exact_lattice_area, lattice_area, slab_top_level
from dofsplat.reference.alpha import slab_blur
from dofsplat.scene import Scene
from dofsplat.scene.camera import Camera, Lens
from dofsplat.view import make_view


def test_lattice_area_table_is_the_lattice_sum():
    radii = np.linspace(POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX, 3001)
    exact = np.array([exact_lattice_area(r) for r in radii])
    error = np.abs(lattice_area(radii) / exact - 1.0)
    assert error.max() < 5e-3 and error[radii > 3.0].max() < 1e-3
    assert lattice_area(np.array([0.5]))[0] == 1.0  # the pixel itself
    assert lattice_area(np.array([0.0, 1e9])).tolist() == lattice_area(
        np.array([POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX])).tolist()  # clamped


def _view(width: int, height: int, aperture: float, focus: float):
    camera = Camera(position=(0.0, 0.0, 0.0), look_at=(0.0, 0.0, -1.0), fov_y=40.0,
                    width=width, height=height)
    return make_view(Scene(camera=camera, lens=Lens(aperture, focus)), np.zeros(3))


def _depth_for_radius(view, radius_px: float) -> float:
    """A depth behind the focus plane whose CoC radius is ``radius_px``."""
    return 1.0 / (view.inverse_focus - radius_px / view.coc_per_inverse_depth)


@pytest.mark.parametrize("radius_px", [0.5, 0.9, 2.3, 7.6, 20.0])
def test_one_pixel_spreads_its_energy_once(radius_px):
    view = _view(64, 64, 0.1, 2.0)
    guard = int(np.ceil(radius_px + 0.5))
    banded = (64 + 2 * guard) ** 2
    color, depth = np.zeros((banded, 4)), np.zeros(banded)
    centre = (32 + guard) * (64 + 2 * guard) + 32 + guard
    color[centre] = (0.5, 0.25, 0.125, 1.0)
    depth[centre] = _depth_for_radius(view, radius_px)
    sums, depth_sums = slab_blur(color, depth, None, view, guard, radius_px)
    np.testing.assert_allclose(sums.sum(axis=0), color[centre], rtol=5e-3)
    np.testing.assert_allclose(depth_sums.sum(axis=0), [depth[centre], 1.0], rtol=5e-3)
    # Its disc reaches R + 1/2; from a coarse level (texels of s = 2^level px) its texel's
    # centre is off by up to s/2 per axis, the disc's edge s wide, and the interpolation
    # to the pixels reaches one texel further.
    level = slab_top_level(radius_px)
    slack = 0.0 if level == 0 else 2.0 * 2 ** level
    reached = np.flatnonzero(sums[:, 3] > 0)
    x, y = reached % 64 - 32, reached // 64 - 32
    assert np.hypot(x, y).max() < radius_px + 0.5 + slack


def test_gathered_surface_stays_opaque_and_beside_share_is_the_previous_gap():
    """A uniform opaque slab over the whole banded image, its CoC radius rising from 1 to 8 px
    across it: coverage 1 everywhere within 2 % (each pixel spreads its energy exactly, but
    neighbours of other radii do not tile a pixel exactly: a second-order effect of the radius's
    gradient, 0.11 px a pixel here; measured 1.5 % at worst); behind a previous slab covering
    the left half in the pinhole view, the share beside it is 0 there and 1 on the right,
    blurred between."""
    view = _view(48, 32, 0.1, 2.0)
    guard = 9
    w, h = 48 + 2 * guard, 32 + 2 * guard
    x = np.tile(np.arange(w), h)
    radius = 1.0 + 7.0 * x / (w - 1)
    color = np.tile([0.3, 0.6, 0.9, 1.0], (w * h, 1))
    depth = np.array([_depth_for_radius(view, r) for r in radius])
    previous = (x < w // 2).astype(np.float64)
    sums, depth_sums = slab_blur(color, depth, previous, view, guard, 8.0)
    np.testing.assert_allclose(sums[:, 3], 1.0, atol=0.02)
    np.testing.assert_allclose(sums[:, :3] / sums[:, 3:], np.broadcast_to([0.3, 0.6, 0.9],
                                                                         (48 * 32, 3)), rtol=1e-9)
    share = (depth_sums[:, 1] / sums[:, 3]).reshape(32, 48)
    assert share[:, :8].max() < 0.01 and share[:, -8:].min() > 0.99
    assert np.all(np.diff(share, axis=1) >= -1e-9)  # rising across the previous slab's edge


@pytest.mark.parametrize("largest_px", [24.0, 40.0])
def test_gathered_surface_stays_opaque_across_pyramid_levels(largest_px):
    """The same uniform slab, its CoC radius rising from 1 px to 24 or 40 across it, so that
    its pixels spread from levels 0 to 1 or 2 of the pyramid (slab_top_level): coverage 1
    within 2.5 % (measured 1.2 and 1.9 %: the radius's gradient, 0.16 and 0.22 px a pixel, and
    the levels' interpolation), the colour exact."""
    view = _view(96, 32, 0.1, 2.0)
    guard = int(np.ceil(largest_px + 0.5))
    w, h = 96 + 2 * guard, 32 + 2 * guard
    radius = 1.0 + (largest_px - 1.0) * np.tile(np.arange(w), h) / (w - 1)
    color = np.tile([0.3, 0.6, 0.9, 1.0], (w * h, 1))
    depth = np.array([_depth_for_radius(view, r) for r in radius])
    assert slab_top_level(largest_px) >= 1
    sums, _ = slab_blur(color, depth, None, view, guard, largest_px)
    np.testing.assert_allclose(sums[:, 3], 1.0, atol=0.025)
    np.testing.assert_allclose(sums[:, :3] / sums[:, 3:], np.broadcast_to([0.3, 0.6, 0.9],
                                                                         (96 * 32, 3)), rtol=1e-9)
