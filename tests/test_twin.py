"""GPU passes vs their NumPy twins, stage by stage (DESIGN §5).

Tolerances: the GPU computes in float32 and the reference in float64, so per-splat values agree
to ~1e-5 relative. Per-pixel sums agree as tightly inside surfaces; a fragment whose pixel
centre sits on the 3-sigma cutoff or on a layer bound (an exact tie in depth) can fall on the
other side on the GPU, which changes a sum by at most one fringe fragment: that is the looser
band, allowed at a small fraction of pixels only.
"""

import dataclasses

import numpy as np
import pytest
from conftest import CARD_OVER_WALL, make_scene

from dofsplat.constants import PINHOLE_LAYERS
from dofsplat.reference import render_view, splat_setup
from dofsplat.scene.camera import Lens
from dofsplat.screen_splats import model_material
from dofsplat.splats import scene_splats

#: (lens, CoC kernel): the disc kernel (the default) at two blurs, the Gaussian at one.
LENSES = {
    "pinhole": (Lens(), "disc"),
    "blurred_near": (Lens(aperture_radius=0.15, focus_distance=3.0), "disc"),
    "blurred_far": (Lens(aperture_radius=0.1, focus_distance=2.0), "disc"),
    "blurred_far_gaussian": (Lens(aperture_radius=0.1, focus_distance=2.0), "gaussian"),
}


def _scene(lens_kernel: tuple[Lens, str], shading: str = "unlit"):
    lens, kernel = lens_kernel
    data = {**CARD_OVER_WALL, "render": {"shading": shading, "kernel": kernel}}
    if shading == "phong":
        data["light"] = [{"direction": [-0.3, -0.5, -1.0], "intensity": 0.9},
                         {"position": [1.0, 1.0, 2.0], "color": [1.0, 0.9, 0.8]}]
        data["model"] = [dict(m, specular=0.4, shininess=20.0) for m in data["model"]]
    return dataclasses.replace(make_scene(data), lens=lens)


def _frame(renderer, scene):
    return renderer.views(scene)[0]


@pytest.mark.parametrize("lens_name", LENSES)
@pytest.mark.parametrize("shading", ["unlit", "phong"])
def test_setup_stage_matches_reference(renderer, lens_name, shading):
    scene = _scene(LENSES[lens_name], shading)
    frame = _frame(renderer, scene)
    gpu = renderer.setup(scene, frame)
    splat_set = scene_splats(scene)
    parts = [splat_setup(splat_set.splats[r.first:r.first + r.count], frame,
                         model_material(r.model))
             for r in splat_set.ranges]
    ref_visible = np.concatenate([p.visible for p in parts])
    assert np.array_equal(gpu.visible, ref_visible)
    assert ref_visible.sum() > 1000
    v = ref_visible
    for name in ("center_px", "screen_covariance", "conic", "amplitude", "half_extent_px",
                 "color", "view_depth", "depth_range", "merge_range", "coc_radius_px",
                 "disc_radius_sigmas", "coc_weight_slope"):
        ref = np.concatenate([getattr(p, name) for p in parts])[v]
        got = getattr(gpu, name)[v]
        scale = np.abs(ref).max()
        np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-5 * scale, err_msg=name)


@pytest.mark.parametrize("lens_name", LENSES)
def test_layers_match_reference(renderer, lens_name):
    scene = _scene(LENSES[lens_name])
    frame = _frame(renderer, scene)
    gpu = renderer.view_layers(scene, frame)
    ref = render_view(scene, scene_splats(scene), frame)
    assert len(gpu.color_weights) == len(ref.color_weights) >= 1
    if lens_name == "pinhole":
        # an opaque pinhole view: the surfaces, and behind the card's silhouette fringe the wall
        assert len(ref.color_weights) == PINHOLE_LAYERS
    else:
        assert len(ref.color_weights) >= 2  # the blurred card's fringe is a layer of its own
    for i, (g, r) in enumerate(zip(gpu.color_weights, ref.color_weights, strict=True)):
        err = np.abs(g - r).max(axis=2)
        # Inside surfaces: nearly every pixel agrees to 1e-3 of full coverage ...
        assert np.mean(err < 1e-3) > 0.99, f"layer {i}: {np.mean(err < 1e-3):.4f}"
        # ... and the tie band (a fringe fragment on the other side) stays small everywhere.
        assert err.max() < 0.05, f"layer {i}: max {err.max():.4f}"
        dg, dr = gpu.layer_depths[i], ref.layer_depths[i]
        assert np.mean(np.abs(dg - dr) <= 1e-6 + 1e-5 * np.abs(dr)) > 0.99


@pytest.mark.parametrize("lens_name", LENSES)
@pytest.mark.parametrize("shading", ["unlit", "phong"])
def test_resolved_image_matches_reference(renderer, lens_name, shading):
    scene = _scene(LENSES[lens_name], shading)
    frame = _frame(renderer, scene)
    gpu = renderer.view_layers(scene, frame).image
    ref = render_view(scene, scene_splats(scene), frame).image
    err = np.abs(gpu - ref).max(axis=2)
    assert np.mean(err < 2e-3) > 0.99
    assert err.max() < 0.1
    assert np.isfinite(gpu).all()
