"""Property tests of the setup stage at the extremes of DESIGN §6, drawn by hypothesis: surfels
anywhere (behind the eye, across the near plane, at any distance, far from the origin), any
orientation (grazing, back-facing), any radius from 0 to far larger than the screen, any
aperture from 0 to enormous and any focus from the near plane to infinity.

For every draw, the NumPy twin and the GL setup stage give finite outputs for every splat they
keep, a positive definite screen covariance, a footprint capped at the viewport, and the GPU
renders a finite image with coverage in [0, 1].
"""

import dataclasses
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dofsplat.constants import MAX_BOUND_VIEWPORTS
from dofsplat.reference.render import screen_splats
from dofsplat.scene import Model, Scene
from dofsplat.scene.camera import Camera, Lens
from dofsplat.splats import scene_splats
from dofsplat.surfels import Surfels

SIZE = (32, 24)
COUNT = 6

unit_normals = st.tuples(*[st.floats(-1, 1)] * 3).filter(
    lambda n: math.sqrt(sum(c * c for c in n)) > 1e-3)


@st.composite
def extreme_scenes(draw) -> Scene:
    origin = np.array(draw(st.tuples(*[st.sampled_from([0.0, 1e3, -1e5, 1e6])] * 3)))
    # Camera at ``origin`` looking down -z: view depth is -z, so z > 0 lies behind the eye.
    depth = draw(st.lists(st.one_of(st.floats(-1e4, -0.05), st.floats(-0.1, 0.1),
                                    st.floats(0.0, 1e2)), min_size=COUNT, max_size=COUNT))
    lateral = draw(st.lists(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)),
                            min_size=COUNT, max_size=COUNT))
    # Lateral offsets scale with depth so that most surfels in front land in or near the view
    # (its half-width is 0.36 x depth).
    position = np.array([(x * max(abs(z), 0.1), y * max(abs(z), 0.1), z)
                         for (x, y), z in zip(lateral, depth, strict=True)]) + origin
    normal = np.array(draw(st.lists(unit_normals, min_size=COUNT, max_size=COUNT)))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    radius = np.array(draw(st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 1e3)),
                                    min_size=COUNT, max_size=COUNT)))
    surfels = Surfels(position, normal, radius, np.full((COUNT, 3), 0.5),
                      area=np.pi * radius**2)
    aperture = draw(st.one_of(st.just(0.0), st.floats(1e-6, 1e4)))
    focus = draw(st.one_of(st.just(math.inf), st.floats(0.05, 1e6)))
    camera = Camera(position=tuple(origin), look_at=tuple(origin - np.array([0.0, 0.0, 1.0])),
                    width=SIZE[0], height=SIZE[1], near=0.05, far=2e4)
    return Scene(camera=camera, lens=Lens(aperture_radius=aperture, focus_distance=focus),
                 models=[Model("cloud", surfels, two_sided=draw(st.booleans()))])


def _assert_sound(screen, label: str) -> None:
    keep = screen.visible
    for name in screen.__dataclass_fields__:
        values = getattr(screen, name)[keep]
        assert np.isfinite(values).all(), f"{label}: {name} not finite"
    vxx, vxy, vyy = screen.screen_covariance[keep].T
    assert (vxx > 0).all() and (vyy > 0).all() and (vxx * vyy - vxy**2 > 0).all(), label
    cap = MAX_BOUND_VIEWPORTS * np.array(SIZE) * (1 + 1e-5)
    assert (screen.half_extent_px[keep] <= cap).all(), label
    assert (screen.amplitude[keep] >= 0).all(), label
    # The tangent-plane range is 0 for a zero-radius disc (no fragment lies on it); the range
    # beyond the disc never is.
    assert (screen.depth_range[keep] >= 0).all(), label
    assert (screen.depth_range[keep] + screen.fringe_depth_range[keep] > 0).all(), label


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=extreme_scenes())
def test_setup_is_sound_at_the_extremes(renderer, scene):
    scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, lod=False))
    frame = renderer.views(scene, "splat")[0]
    _assert_sound(screen_splats(scene_splats(scene), frame), "reference")
    _assert_sound(renderer.setup(scene, frame), "GL")
    image = renderer.render(scene)
    assert np.isfinite(image).all() and image.min() >= 0 and image[..., 3].max() <= 1 + 1e-5
