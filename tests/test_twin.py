"""GPU passes vs their NumPy twins, stage by stage (DESIGN §5).

Tolerances: the GPU computes in float32 and the reference in float64, so per-splat values agree
to ~1e-5 relative. Per-pixel sums agree as tightly inside surfaces; a fragment whose pixel
centre sits on the 3-sigma cutoff or on a layer bound (an exact tie in depth) can fall on the
other side on the GPU, which changes a sum by at most one fringe fragment. Layer-bound ties and
most cutoff ties sit at silhouettes: the comparisons (tests/compare.py) are tight outside the
silhouette band of the reference's own layers (SILHOUETTE_PX about each coverage or depth
discontinuity) and looser inside it; a cutoff tie inside a surface is allowed at a few counted
pixels (TIES), by at most one cutoff fragment's weight.
"""

import dataclasses

import numpy as np
import pytest
from compare import assert_images_match, cutoff_fragment_weight, view_band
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


#: The band: pixels within 1 px of a coverage or depth discontinuity of the reference's layers.
#: Measured on these scenes: outside it the layers and images agree to <= 3e-6 (k = 0 leaves a
#: blurred silhouette's 1e-4 just outside); the band is 30-40 % of these small views (the card's
#: and the wall's silhouettes, and their blurred fringes).
SILHOUETTE_PX = 1
#: Cutoff ties inside surfaces, outside the band: measured 1 pixel (in the wall's hidden layer
#: behind the card, pinhole and blurred_near), 0 elsewhere; each within one cutoff fragment.
TIES = 3
#: Outside the band: float32 sums of the few dozen fragments of a pixel, ~1e-6 relative to
#: sums <= ~1.1 (measured <= 2.5e-6 for the layers' sums, <= 4e-6 for the resolved image).
LAYER_TOL = IMAGE_TOL = 1e-4
#: Inside the band: a fringe fragment on the other side of a tie changes a layer's sums by its
#: weight, at most what the old whole-image bounds allowed (measured <= 1.7e-4 on these scenes);
#: the resolve divides and composites such sums, hence the image's looser bound.
LAYER_BAND_TOL, IMAGE_BAND_TOL = 0.05, 0.1
#: Layer bounds (view depth / depth scale, in [0, 1]): float32 far ends, 1e-6 + 1e-5 relative
#: (measured <= 5e-11). Inside the band a layer-bound tie may switch a pixel's bound to the
#: surface behind (any value in [0, 1]), at no more band pixels than 1 % of the view.
DEPTH_TOL = 1e-6 + 1e-5

#: Opacity of the card in the transparent cases (the wall shows through it: more layers).
SEE_THROUGH = 0.5


def _scene(lens_kernel: tuple[Lens, str], shading: str = "unlit", card_opacity: float = 1.0):
    lens, kernel = lens_kernel
    data = {**CARD_OVER_WALL, "render": {"shading": shading, "kernel": kernel}}
    if card_opacity != 1.0:
        data["model"] = [dict(CARD_OVER_WALL["model"][0], opacity=card_opacity),
                         *CARD_OVER_WALL["model"][1:]]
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
@pytest.mark.parametrize("card_opacity", [1.0, SEE_THROUGH], ids=["opaque", "transparent"])
def test_layers_match_reference(renderer, lens_name, card_opacity):
    scene = _scene(LENSES[lens_name], card_opacity=card_opacity)
    frame = _frame(renderer, scene)
    gpu = renderer.view_layers(scene, frame)
    ref = render_view(scene, scene_splats(scene), frame)
    assert len(gpu.color_weights) == len(ref.color_weights) >= 1
    if card_opacity < 1.0:
        assert len(ref.color_weights) >= 2  # the wall behind the see-through card
    elif lens_name == "pinhole":
        # an opaque pinhole view: the surfaces, and behind the card's silhouette fringe the wall
        assert len(ref.color_weights) == PINHOLE_LAYERS
    else:
        assert len(ref.color_weights) >= 2  # the blurred card's fringe is a layer of its own
    band = view_band(ref, k=SILHOUETTE_PX)
    tie = cutoff_fragment_weight(ref.screen) * 1.01  # one cutoff fragment (float32 weight)
    for i, (g, r) in enumerate(zip(gpu.color_weights, ref.color_weights, strict=True)):
        assert_images_match(g, r, band, tol=LAYER_TOL, band_tol=LAYER_BAND_TOL, ties=TIES,
                            tie_tol=tie, what=f"layer {i} (sum rho c, sum rho)")
        assert_images_match(gpu.layer_depths[i], ref.layer_depths[i], band, tol=DEPTH_TOL,
                            band_tol=1.0, max_band_outliers=band.size // 100,
                            what=f"layer {i} bound")


@pytest.mark.parametrize("lens_name", LENSES)
@pytest.mark.parametrize("shading", ["unlit", "phong"])
@pytest.mark.parametrize("card_opacity", [1.0, SEE_THROUGH], ids=["opaque", "transparent"])
def test_resolved_image_matches_reference(renderer, lens_name, shading, card_opacity):
    scene = _scene(LENSES[lens_name], shading, card_opacity)
    frame = _frame(renderer, scene)
    gpu = renderer.view_layers(scene, frame).image
    ref = render_view(scene, scene_splats(scene), frame)
    # A cutoff tie in a visible layer moves the pixel's normalised colour by at most the
    # fragment's share of the coverage (~1) times the colour contrast (<= 1).
    tie = cutoff_fragment_weight(ref.screen) * 1.01
    assert_images_match(gpu, ref.image, view_band(ref, k=SILHOUETTE_PX), tol=IMAGE_TOL,
                        band_tol=IMAGE_BAND_TOL, ties=TIES, tie_tol=tie, what="resolved image")
    if card_opacity < 1.0:
        # the wall's checker shows through the card: the see-through case means something
        opaque = _scene(LENSES[lens_name], shading)
        opaque_image = render_view(opaque, scene_splats(opaque), frame).image
        assert np.abs(ref.image - opaque_image).max() > 0.1
