"""The numerically delicate spots of DESIGN §6: each renders finite output with the documented
behaviour, on the GPU and (where it is cheap) in the NumPy reference."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import CARD_OVER_WALL, make_scene

from dofsplat.reference import render_reference
from dofsplat.scene import Model
from dofsplat.scene.camera import Lens
from dofsplat.surfels import Surfels


def _small(data=CARD_OVER_WALL, **lens):
    scene = make_scene({**data, "camera": {**data["camera"], "width": 48, "height": 36}})
    return dataclasses.replace(scene, lens=Lens(**lens)) if lens else scene


def _finite(image):
    assert image.dtype == np.float32 and np.isfinite(image).all()
    assert image.min() >= 0.0 and image[..., 3].max() <= 1.0 + 1e-5
    return image


@pytest.mark.parametrize("lens", [
    {"aperture_radius": 0.0},
    {"aperture_radius": 1e3, "focus_distance": 2.0},      # enormous: CoC far beyond the screen
    {"aperture_radius": 0.05, "focus_distance": 0.05},    # focus at the near plane
    {"aperture_radius": 0.05, "focus_distance": math.inf},
    {"aperture_radius": 0.05, "focus_distance": 1e-6},    # focus in front of the near plane
])
@pytest.mark.parametrize("method", ["splat", "accum", "postfilter"])
def test_lens_extremes_are_finite(renderer, lens, method):
    scene = _small(**lens)
    image = _finite(renderer.render(scene, method=method, samples=8))
    if lens["aperture_radius"] >= 1e3 and method == "splat":
        # Off the focus plane the blur spreads each splat's energy over far more than the
        # screen (its bound capped at one viewport), so the wall fades to a faint veil, while the
        # card on the focus plane (z = 2) stays sharp and opaque.
        assert image[18, 24, 3] > 0.99
        assert image[2, 2, 3] < 0.05


def test_huge_aperture_matches_reference(renderer):
    scene = _small(aperture_radius=50.0, focus_distance=2.0)
    gpu, ref = renderer.render(scene), render_reference(scene)
    assert np.abs(gpu - ref).max() < 0.02


def _plane_model(z, size=1.0, spacing=0.05, normal=(0.0, 0.0, 1.0), radius=None, offset=(0, 0, 0)):
    n = max(int(size / spacing), 1)
    g = (np.arange(n) + 0.5) / n * size - size / 2
    x, y = np.meshgrid(g, g)
    pos = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], 1) + np.asarray(offset)
    count = len(pos)
    r = np.full(count, spacing if radius is None else radius)
    return Model("plane", Surfels(pos, np.tile(normal, (count, 1)), r,
                                  np.full((count, 3), 0.7), area=np.full(count, spacing**2)))


def _scene_of(*models, **lens):
    base = _small()
    return dataclasses.replace(base, models=list(models), lens=Lens(**lens) if lens else Lens())


def test_surfels_behind_camera_and_across_the_near_plane_are_culled(renderer):
    behind = _plane_model(z=3.0, size=4.0)               # camera at z = 2 looks down -z
    crossing = _plane_model(z=1.99, size=4.0, spacing=0.01)  # 1 cm in front of the eye: < near
    visible = _plane_model(z=0.0)
    for scene in (_scene_of(behind, visible), _scene_of(crossing, visible),
                  _scene_of(behind, crossing, visible, aperture_radius=0.1, focus_distance=2.0)):
        image = _finite(renderer.render(scene))
        ref = render_reference(scene)
        assert np.abs(image - ref).max() < 0.05
        assert image[18, 24, 3] > 0.99  # the visible plane is there, unhidden by the culled ones


def test_back_faces_culled_unless_two_sided(renderer):
    away = _plane_model(z=0.0, normal=(0.0, 0.0, -1.0))
    assert _finite(renderer.render(_scene_of(away)))[..., 3].max() == 0.0
    two_sided = dataclasses.replace(away, two_sided=True)
    assert _finite(renderer.render(_scene_of(two_sided)))[18, 24, 3] > 0.99


@pytest.mark.parametrize("angle_deg", [80.0, 89.0, 89.99, 90.0])
def test_grazing_angles_are_finite(renderer, angle_deg):
    tilt = math.radians(angle_deg)
    plane = _plane_model(z=0.0, size=2.0, spacing=0.02)
    rot = np.array([[1, 0, 0], [0, math.cos(tilt), -math.sin(tilt)],
                    [0, math.sin(tilt), math.cos(tilt)]])
    s = plane.surfels
    model = dataclasses.replace(plane, surfels=Surfels(s.position @ rot.T, s.normal @ rot.T,
                                                       s.radius, s.color, s.alpha, s.area))
    for lens in ({}, {"aperture_radius": 0.05, "focus_distance": 1.0}):
        scene = _scene_of(model, **lens)
        gpu = _finite(renderer.render(scene))
        assert np.abs(gpu - render_reference(scene)).max() < 0.05


def test_sub_pixel_and_larger_than_screen_splats(renderer):
    tiny = _plane_model(z=-30.0, size=2.0, spacing=0.004)  # ~0.02 px surfels, far away
    image = _finite(renderer.render(_scene_of(tiny)))
    assert image[..., 3].max() > 0.99  # still covered: the prefilter keeps them >= ~1 px
    huge = _plane_model(z=1.9, size=0.3, spacing=0.1, radius=0.1)  # 0.1 from the eye: >> screen
    _finite(renderer.render(_scene_of(huge)))
    _finite(renderer.render(_scene_of(huge, aperture_radius=0.1, focus_distance=1.0)))


def test_radius_zero_and_zero_area_are_finite(renderer):
    model = _plane_model(z=0.0, radius=0.0)
    image = _finite(renderer.render(_scene_of(model)))
    assert image[..., 3].max() <= 1.0
    s = model.surfels
    no_area = dataclasses.replace(model, surfels=Surfels(s.position, s.normal, s.radius * 0 + 0.05,
                                                         s.color, s.alpha, s.area * 0))
    assert _finite(renderer.render(_scene_of(no_area)))[..., 3].max() == 0.0


def test_far_from_the_origin_matches_the_origin(renderer):
    """Geometry is uploaded relative to the scene centre, so a scene 10^5 units away renders
    the same image as at the origin."""
    near = _small(aperture_radius=0.05, focus_distance=2.0)
    far_away = np.array([1e5, -2e5, 3e5])
    moved = [dataclasses.replace(m, surfels=dataclasses.replace(m.surfels,
             position=m.surfels.position + far_away)) for m in near.models]
    cam = near.camera
    far_cam = dataclasses.replace(cam, position=tuple(np.add(cam.position, far_away)),
                                  look_at=tuple(np.add(cam.look_at, far_away)))
    a = renderer.render(near)
    b = renderer.render(dataclasses.replace(near, models=moved, camera=far_cam))
    assert np.abs(a - b).max() < 2e-3


def test_coverage_fades_to_zero_at_fringes_without_blow_up(renderer):
    scene = _scene_of(_plane_model(z=0.0, size=0.5, spacing=0.02), aperture_radius=0.05,
                      focus_distance=1.0)  # a blurred card over the empty background
    view = renderer.view_layers(scene, renderer.frames(scene)[0])
    fringe = [(cw[..., 3] > 0) & (cw[..., 3] < 0.05) for cw in view.color_weights]
    assert all(np.isfinite(cw).all() for cw in view.color_weights)
    assert any(f.any() for f in fringe)  # there are near-empty fringe pixels ...
    _finite(view.image)  # ... and the resolve does not divide them into garbage


@pytest.mark.parametrize("count", [0, 1])
def test_zero_and_one_surfel(renderer, count):
    scene = _scene_of(_plane_model(z=0.0, size=0.05, spacing=0.05)) if count else _scene_of()
    if count:
        assert scene.surfel_count == 1
    for method in ("splat", "accum", "postfilter"):
        image = _finite(renderer.render(scene, method=method, samples=4))
        if count == 0:
            background = np.broadcast_to(scene.render.background, image[..., :3].shape)
            np.testing.assert_allclose(image[..., :3], background, atol=1e-6)
            assert renderer.stats["splats"] == 0
