"""Thin lens: the CoC formula, the lens samples, and the CoC geometry of method "accum"."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import make_scene

from dofsplat.scene import camera
from dofsplat.scene.camera import Camera, Lens, coc_radius_px, max_coc_radius_px
from dofsplat.view import lens_samples


def test_coc_formula_and_limits():
    cam = Camera(height=240, fov_y=40.0)
    lens = Lens(aperture_radius=0.1, focus_distance=2.0)
    eta = 240 / (2 * math.tan(math.radians(20)))
    assert cam.eta == pytest.approx(eta)
    assert coc_radius_px(4.0, cam, lens) == pytest.approx(eta * 0.1 * 0.25)
    assert coc_radius_px(2.0, cam, lens) == 0.0
    at_inf = Lens(aperture_radius=0.1, focus_distance=math.inf)
    assert coc_radius_px(1.0, cam, at_inf) == pytest.approx(eta * 0.1)
    assert coc_radius_px(1e30, cam, at_inf) == pytest.approx(0.0)



def test_max_coc_radius_is_the_nearest_or_farthest_point_in_view(monkeypatch):
    cam = Camera(width=100, height=100, fov_y=90.0, near=0.5, far=50.0)  # |x / z| <= 1 inside
    lens = Lens(aperture_radius=0.1, focus_distance=1.0)
    inside = np.array([[0.0, 0.0, -2.0], [0.5, 0.0, -4.0], [0.0, 9.0, -10.0]])
    # Each would have a larger CoC than the farthest point inside: beside, before near, beyond
    # far, behind the camera.
    outside = np.array([[30.0, 0.0, -20.0], [0.0, 0.0, -0.1], [0.0, 0.0, -100.0], [0.0, 0.0, 1.0]])
    eye_from_world = cam.view_matrix()
    expected = float(coc_radius_px(np.array([2.0, 10.0]), cam, lens).max())
    points = [inside[:1], np.vstack([outside, inside[1:]])]
    assert max_coc_radius_px(points, eye_from_world, cam, lens) == expected
    monkeypatch.setattr(camera, "COC_BATCH", 2)  # the same over batches
    assert max_coc_radius_px(points, eye_from_world, cam, lens) == expected
    assert max_coc_radius_px([outside], eye_from_world, cam, lens) == 0.0
    assert max_coc_radius_px([], eye_from_world, cam, lens) == 0.0


def test_render_stats_max_coc_follows_lens_and_pose(renderer):
    """The renderer keeps the surfels' depth extent in view while only the lens changes; its
    max_coc_px is the direct pass's for every lens and camera pose, and for another scene."""
    from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene

    base = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=32, height=24)
    turned = dataclasses.replace(base.camera, look_at=(1.5, 0.2, 0.0))
    refocused = dataclasses.replace(base.lens, focus_distance=6.0)
    cases = [base, dataclasses.replace(base, lens=refocused),
             dataclasses.replace(base, camera=turned), dataclasses.replace(base, lens=Lens()),
             apply_overrides(base, width=48, height=24)]
    for scene in cases:
        renderer.render(scene)
        cam = scene.camera
        direct = max_coc_radius_px((m.positions for m in scene.models), cam.view_matrix(), cam,
                                   scene.lens)
        assert renderer.stats["max_coc_px"] == pytest.approx(direct, rel=1e-5)

@pytest.mark.parametrize("count", [1, 7, 64, 256])
def test_lens_samples_cover_the_disc_evenly(count):
    s = lens_samples(count)
    r = np.linalg.norm(s, axis=1)
    assert s.shape == (count, 2) and np.all(r <= 1.0 + 1e-12)
    if count >= 64:
        # Stratified: the mean is near the centre and E[r^2] near 1/2 (uniform disc).
        assert np.linalg.norm(s.mean(axis=0)) < 0.05
        assert np.mean(r**2) == pytest.approx(0.5, abs=0.02)
        # Each ring of equal area holds its share of the samples.
        ring = np.minimum((r**2 * 4).astype(int), 3)
        assert np.all(np.abs(np.bincount(ring, minlength=4) / count - 0.25) < 0.05)


def _point_scene(depth: float, lens: Lens, width: int = 96):
    """A tiny bright disc (one surfel cluster) on the optical axis at ``depth``."""
    data = {
        "camera": {"position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0], "fov_y": 30.0,
                   "width": width, "height": width},
        "model": [{"shape": "sphere", "radius": 0.004 * depth, "spacing": 0.001 * depth,
                   "color": [1.0, 1.0, 1.0], "translate": [0.0, 0.0, -depth]}],
    }
    return dataclasses.replace(make_scene(data), lens=lens)


def _second_moment(image: np.ndarray) -> float:
    """E[r^2] in px^2 of the image's intensity about its centroid."""
    w = image[..., :3].sum(axis=2).astype(np.float64)
    y, x = np.mgrid[: w.shape[0], : w.shape[1]] + 0.5
    cx, cy = (w * x).sum() / w.sum(), (w * y).sum() / w.sum()
    return float((w * ((x - cx) ** 2 + (y - cy) ** 2)).sum() / w.sum())


@pytest.mark.parametrize("depth,focus", [(1.0, 2.0), (4.0, 2.0), (2.0, math.inf)])
def test_accum_blur_disc_has_the_predicted_radius(renderer, depth, focus):
    """A point's blur under lens sampling is a disc of radius R(z): its second moment grows by
    R^2/2 over the pinhole spot's (the uniform disc's E[r^2] = R^2/2)."""
    lens = Lens(aperture_radius=0.15, focus_distance=focus)
    scene = _point_scene(depth, lens)
    expected_r = float(coc_radius_px(depth, scene.camera, lens))
    assert 6.0 < expected_r < 30.0
    pinhole = renderer.render(dataclasses.replace(scene, lens=Lens()))
    blurred = renderer.render(scene, method="accum", samples=256)
    grown = _second_moment(blurred) - _second_moment(pinhole)
    measured_r = math.sqrt(2 * grown)
    assert measured_r == pytest.approx(expected_r, rel=0.05)
    # The support ends at R: nothing beyond R + the pinhole spot's extent (~2 px).
    w = blurred[..., :3].sum(axis=2)
    y, x = np.mgrid[: w.shape[0], : w.shape[1]] + 0.5
    r = np.hypot(x - w.shape[1] / 2, y - w.shape[0] / 2)
    assert w[r > expected_r + 2.5].sum() < 1e-3 * w.sum()
    # The fast method spreads the same point with the Gaussian of the same variance.
    fast = renderer.render(scene, method="splat")
    fast_r = math.sqrt(2 * (_second_moment(fast) - _second_moment(pinhole)))
    assert fast_r == pytest.approx(expected_r, rel=0.05)
