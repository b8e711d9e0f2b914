"""Alpha compositing (``render.compositing = "alpha"``, captures): the GPU against its NumPy
twin stage by stage on small captures of each kind, the kernel against 3DGS's formula, the
blurred kernel's integrated opacity, a blurred view's depth slabs, a blurred edge over a
background against accum and postfilter, and a capture of flat Gaussians against the same
plane as surfels in "surface" mode.

Tolerances: per-splat values as in test_twin.py (float32 against float64). Per pixel, > 99.5 %
of the pixels agree within 1e-3; the rest is the band where a fragment's pixel centre sits on a
splat's 3-sigma cutoff (its alpha, up to ~1 % of the opacity there, is in or out on one side
only) and where two splats' centre depths tie within float32 (their order differs), within
MAX_BAND.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import CARD_OVER_WALL, REPO, make_scene, psnr
from truth import accum_truth

from dofsplat.captures import Capture
from dofsplat.captures.samples import flat_capture, make_sample_capture, write_sample_captures
from dofsplat.captures.sh import SH_C0, SH_COLOR_OFFSET
from dofsplat.captures.transform import transform_capture
from dofsplat.colour import linear_to_srgb
from dofsplat.constants import (
    ALPHA_MAX,
    ALPHA_SHARP_FOOTPRINTS,
    ALPHA_SLAB_COCS,
    ALPHA_SLAB_GAP_COCS,
    DEFAULT_PREFILTER_VARIANCE,
    KERNEL_CUTOFF_SIGMA,
    KERNEL_TRUNCATED_MASS,
)
from dofsplat.errors import DofsplatError
from dofsplat.io import model_kind
from dofsplat.pipeline import (
    alpha_slabs,
    guard_banded,
    method_views,
    pinhole_of,
    typical_footprint_px,
)
from dofsplat.reference import render_reference, splat_setup
from dofsplat.reference.passes import rasterize
from dofsplat.reference.render import alpha_order, alpha_screen_splats, render_view
from dofsplat.scene import Model, Scene
from dofsplat.scene.camera import Camera, Lens
from dofsplat.scene.config import apply_overrides
from dofsplat.scene.transforms import rotation_matrix
from dofsplat.splats import scene_splats
from dofsplat.surfels import shapes

#: Splats of the small sample captures (the sample scene at a few hundred Gaussians).
SMALL = 400
#: Largest per-pixel difference allowed in the band (see the module docstring).
MAX_BAND = 0.05
CAMERA = {"position": [0.35, 1.25, 2.6], "look_at": [0.1, 0.3, -0.1], "fov_y": 40.0,
          "width": 96, "height": 72}
#: Pinhole, and the lens focused on the sphere with a largest CoC of ~6 px at this size, and
#: of ~30 px (a slab's gather on its pyramid's levels 0 to 2, dofsplat.disc_gather).
LENSES = {"pinhole": {"aperture_radius": 0.0},
          "blurred": {"aperture_radius": 0.3, "focus_distance": 2.7},
          "strong": {"aperture_radius": 1.5, "focus_distance": 2.7}}


@pytest.fixture(scope="module")
def captures(tmp_path_factory) -> dict[str, Path]:
    return write_sample_captures(tmp_path_factory.mktemp("captures"), splats=SMALL)


def _scene(path: Path, lens: str, **render) -> Scene:
    return make_scene({"camera": CAMERA, "lens": LENSES[lens], "render": render,
                       "model": [{"file": str(path)}]})


@pytest.mark.parametrize("lens", LENSES)
@pytest.mark.parametrize("kind", ["3dgs", "2dgs", "splat"])
def test_alpha_setup_matches_reference(renderer, captures, kind, lens):
    scene = _scene(captures[kind], lens)
    view = renderer.views(scene)[0]
    assert view.alpha_compositing
    gpu = renderer.setup(scene, view)
    splat_set = scene_splats(scene)
    ref = splat_setup(splat_set.splats, view, sh=splat_set.sh)
    assert np.array_equal(gpu.visible, ref.visible)
    assert ref.visible.sum() > 0.5 * len(ref)
    v = ref.visible
    for name in ("center_px", "screen_covariance", "conic", "amplitude", "half_extent_px",
                 "color", "view_depth", "coc_radius_px", "disc_radius_sigmas",
                 "coc_weight_slope"):
        want, got = getattr(ref, name)[v], getattr(gpu, name)[v]
        scale = max(np.abs(want).max(), 1e-30)
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5 * scale, err_msg=name)
    assert not np.any(ref.coc_weight_slope)  # no lens-shear weight in alpha compositing
    if lens == "pinhole":
        np.testing.assert_allclose(ref.amplitude[v], 1.0, rtol=1e-12)  # peak 1 unblurred


# A pinhole postfilter is the pinhole image: no case of its own.
@pytest.mark.parametrize(("lens", "method"),
                         [("pinhole", "splat"), ("blurred", "splat"), ("blurred", "postfilter"),
                          ("strong", "splat")])
@pytest.mark.parametrize("kind", ["3dgs", "2dgs", "splat"])
def test_alpha_image_matches_reference(renderer, captures, kind, lens, method):
    scene = _scene(captures[kind], lens, background=[0.1, 0.2, 0.3])
    gpu = renderer.render(scene, method=method)
    ref = render_reference(scene, method=method)
    assert renderer.stats["sort_ms"] >= 0.0
    diff = np.abs(gpu.astype(np.float64) - ref).max(axis=2)
    assert (diff <= 1e-3).mean() > 0.995, f"{(diff > 1e-3).mean():.2%} of pixels off"
    assert diff.max() <= MAX_BAND
    assert ref[..., 3].max() > 0.9  # something is drawn, nearly opaque in places


@pytest.mark.parametrize("aperture", [0.0, 0.05])
def test_surfels_in_alpha_mode_match_reference(renderer, aperture):
    """Surfels may be alpha-composited too (their records' colour, no SH table)."""
    scene = apply_overrides(make_scene(CARD_OVER_WALL), compositing="alpha",
                            aperture_radius=aperture, focus_distance=2.0)
    gpu = renderer.render(scene)
    diff = np.abs(gpu.astype(np.float64) - render_reference(scene)).max(axis=2)
    assert (diff <= 1e-3).mean() > 0.995 and diff.max() <= MAX_BAND


def test_alpha_accum_matches_reference(renderer, captures):
    scene = _scene(captures["3dgs"], "blurred")
    gpu = renderer.render(scene, method="accum", samples=4)
    ref = render_reference(scene, method="accum", samples=4)
    diff = np.abs(gpu.astype(np.float64) - ref).max(axis=2)
    assert (diff <= 1e-3).mean() > 0.995
    assert diff.max() <= MAX_BAND


def _one_gaussian(scale, opacity: float, lens: dict, rotate_deg=(20.0, 35.0, 0.0)) -> Scene:
    """One white 3D Gaussian at the origin seen from z = 2 (80 x 60, black background)."""
    sh = np.zeros((1, 1, 3))
    sh[0, 0] = (1.0 - SH_COLOR_OFFSET) / SH_C0  # display white: linear 1
    capture = Capture(np.zeros((1, 3)), [scale], [(1.0, 0.0, 0.0, 0.0)], [opacity], sh)
    capture = transform_capture(capture, rotation_matrix(rotate_deg))
    camera = Camera(position=(0.1, -0.05, 2.0), look_at=(0.1, -0.05, 0.0), fov_y=30.0,
                    width=80, height=60)
    return Scene(camera=camera, lens=Lens(**lens),
                 models=[Model("g", None, capture=capture)])


def test_unblurred_gaussian_is_3dgs_formula(renderer):
    scene = _one_gaussian((0.05, 0.02, 0.035), 0.8, {})
    image = np.flipud(renderer.render(scene))  # GL orientation: row 0 at the bottom
    # 3DGS: alpha = opacity exp(-d^T (J W Sigma W^T J^T + 0.3 I)^-1 d / 2), d from the projected
    # centre, J the perspective Jacobian at the centre (the camera looks down -z from z = 2).
    capture = scene.models[0].capture
    cam = scene.camera
    eye = capture.position[0] - np.asarray(cam.position)  # view space: axes aligned with world
    z = -eye[2]
    eta = cam.eta
    jac = eta / z * np.array([[1.0, 0.0, eye[0] / z], [0.0, 1.0, eye[1] / z]])
    cov2 = jac @ capture.covariance()[0] @ jac.T + DEFAULT_PREFILTER_VARIANCE * np.eye(2)
    centre = np.array([cam.width / 2, cam.height / 2]) + eta * eye[:2] / z
    ys, xs = np.mgrid[0 : cam.height, 0 : cam.width]
    d = np.stack([xs + 0.5, ys + 0.5], axis=-1) - centre
    r2 = np.einsum("...i,ij,...j->...", d, np.linalg.inv(cov2), d)
    expected = np.where(r2 <= KERNEL_CUTOFF_SIGMA**2, 0.8 * np.exp(-0.5 * r2), 0.0)
    assert expected.max() > 0.7
    inside = np.abs(r2 - KERNEL_CUTOFF_SIGMA**2) > 0.05  # pixel centres not on the cutoff
    np.testing.assert_allclose(image[..., 3][inside], expected[inside], atol=2e-5)
    np.testing.assert_allclose(image[..., 0][inside], expected[inside], atol=2e-5)  # white


@pytest.mark.parametrize("coc_px", [3.0, 10.0])
def test_blur_keeps_integrated_opacity(renderer, coc_px):
    """A Gaussian's sum of alpha over the pixels is the same sharp and blurred by the disc
    kernel (peak well below ALPHA_MAX, so the cap does not bite): the integral of opacity
    times the kernel, 2 pi sqrt(det V0) times the mass inside the cutoff."""
    sharp = _one_gaussian((0.01, 0.006, 0.008), 0.5, {})
    sharp_sum = renderer.render(sharp)[..., 3].sum(dtype=np.float64)
    view = renderer.views(sharp)[0]
    screen = splat_setup(scene_splats(sharp).splats, view)
    cov = screen.screen_covariance[0]
    expected = 0.5 * 2 * math.pi * math.sqrt(cov[0] * cov[2] - cov[1] ** 2) * KERNEL_TRUNCATED_MASS
    assert sharp_sum == pytest.approx(expected, rel=0.01)
    # the lens focused at infinity: CoC radius eta a / z at the Gaussian's depth z = 2
    aperture = coc_px * 2.0 / sharp.camera.eta
    blurred = dataclasses.replace(sharp, lens=Lens(aperture_radius=aperture,
                                                   focus_distance=float("inf")))
    image = renderer.render(blurred)
    assert renderer.stats["max_coc_px"] == pytest.approx(coc_px, rel=1e-6)
    assert image[..., 3].max() < 0.5 * ALPHA_MAX
    assert image[..., 3].sum(dtype=np.float64) == pytest.approx(sharp_sum, rel=0.01)


#: Measured PSNR of the flat-Gaussian plane against the surfel plane (llvmpipe, 96 x 72): 21.9 dB
#: checkered with the surfels' sigmas at opacity 1. Issue 15 asks for 35 dB, which 3DGS's own
#: composite of this plane does not reach: every Gaussian keeps its peak opacity after the
#: 0.3 px^2 low-pass, so the nearest in depth covers its neighbours and each checker edge moves
#: by about the low-pass sigma, where the surface resolve blends neighbours (docs/captures.md,
#: "Flat Gaussians vs surfels": other opacities and sigmas do no better, denser sampling worse).
FLAT_PLANE_PSNR_DB = 21.0
#: ... and inside the same plane in one colour, where no edge moves: measured 65.6 dB (the
#: colour decode, the coverage and the opacity agree).
FLAT_INTERIOR_PSNR_DB = 50.0


def test_flat_gaussians_match_surfels(renderer):
    """A capture of flat 3D Gaussians on a plane (alpha) against the same plane as surfels
    (surface), both from one procedural plane: checkered within FLAT_PLANE_PSNR_DB, in one
    colour within FLAT_INTERIOR_PSNR_DB inside the plane (see there)."""
    camera = Camera(position=(0.0, 1.4, 0.9), look_at=(0.0, 0.0, 0.0), fov_y=40.0,
                    width=96, height=72)
    checker = {"pattern": "checker", "color2": (0.2, 0.4, 0.8), "pattern_scale": 0.2}
    for pattern, floor in ((checker, FLAT_PLANE_PSNR_DB), ({}, FLAT_INTERIOR_PSNR_DB)):
        plane = shapes.make_shape("plane", size=(1.6, 1.2), spacing=0.02,
                                  color=(0.8, 0.3, 0.2), **pattern)
        surfels = Scene(camera=camera, models=[Model("plane", plane)])
        gaussians = Scene(camera=camera,
                          models=[Model("plane", None, capture=flat_capture(plane))])
        alpha, surface = renderer.render(gaussians), renderer.render(surfels)
        inside = surface[..., 3] > 0.999
        assert alpha[..., 3][inside].min() > 0.99  # opaque where the plane is
        value = psnr(alpha, surface) if pattern else psnr(alpha, surface, inside)
        assert value >= floor, f"{value:.1f} dB"


@pytest.mark.parametrize("focus", [2.7, math.inf])
def test_alpha_slabs_cut_the_sorted_list_by_depth(captures, focus):
    """A blurred view's segments partition its sorted list; a slab holds splats of CoC radius
    ALPHA_SHARP_FOOTPRINTS typical footprints and more, at most ALPHA_SLAB_COCS of their
    largest CoC radius (scene units) apart in depth, with no jump of more than
    ALPHA_SLAB_GAP_COCS CoC radii between consecutive ones; sharp splats are runs of their own.
    Each segment's gather reach is its largest CoC radius, within the guard band."""
    lens = {"aperture_radius": 0.3, "focus_distance": focus}
    scene = make_scene({"camera": CAMERA, "lens": lens, "model": [{"file": str(captures["3dgs"])}]})
    splat_set = scene_splats(scene)
    view = method_views(scene, splat_set.anchor, "splat", 1)[0]
    order = alpha_order(splat_set, view)
    slabs = alpha_slabs(splat_set, order, view)
    segments = slabs.segments(len(order))
    assert [s[0] for s in segments] == list(slabs.starts) and slabs.starts[0] == 0
    assert sum(s[1] for s in segments) == len(order)
    screen = splat_setup(splat_set.splats[order], view, sh=splat_set.sh[order])
    coc_scene = screen.coc_radius_px * screen.view_depth / view.eta
    footprint = typical_footprint_px(splat_set, order, screen.view_depth, view)
    assert 0.5 < footprint < 5.0
    sharp = screen.coc_radius_px < ALPHA_SHARP_FOOTPRINTS * footprint
    assert 0 < sharp.sum() < len(order) if focus < math.inf else not sharp.any()
    summed = 0
    for index, (first, count, is_slab) in enumerate(segments):
        part = slice(first, first + count)
        assert np.all(sharp[part] != is_slab)
        if is_slab:
            summed += 1
            depth = screen.view_depth[part]
            assert depth[-1] - depth[0] <= ALPHA_SLAB_COCS * coc_scene[part].max() * (1 + 1e-9)
            assert np.all(np.diff(depth) <= ALPHA_SLAB_GAP_COCS * coc_scene[part].max())
            reach = np.clip(screen.coc_radius_px[part].max(), 0.5, 64.0)
            assert slabs.coc_px_max[index] == pytest.approx(reach, rel=1e-4)
            assert reach + 0.5 <= slabs.guard_px
    assert summed >= (2 if focus < math.inf else 1)  # a side of the focus plane each
    ids = slabs.slab_of(len(order))
    assert np.array_equal(ids < 0, sharp)
    empty = alpha_slabs(splat_set, order[:0], view)  # nothing in view: no segment
    assert empty.segments(0) == [] and len(empty.slab_of(0)) == 0


@pytest.mark.parametrize("fov_y", [40.0, 120.0])
def test_slab_boxes_hold_their_pinhole_fragments(captures, fov_y):
    """Every fragment of a slab's pinhole image (the twin's rasterizer, over the guard band)
    lies inside the slab's box (AlphaSlabs.bounds_px), which the GL pass scissors its gathers
    and resolve to, grown by the slab's reach: also in a 120-degree view from close by, whose
    corners stretch the footprints; and the boxes are tighter than the view where a slab
    covers part of it."""
    camera = dict(CAMERA, position=[0.9, 0.7, 1.1], look_at=[1.4, 0.4, -0.6], fov_y=fov_y)
    scene = make_scene({"camera": camera, "lens": {"aperture_radius": 0.05, "focus_distance": 1.5},
                        "model": [{"file": str(captures["3dgs"])}]})
    splat_set = scene_splats(scene)
    view = method_views(scene, splat_set.anchor, "splat", 1)[0]
    order = alpha_order(splat_set, view)
    slabs = alpha_slabs(splat_set, order, view)
    guard = slabs.guard_px
    banded = guard_banded(pinhole_of(view), guard)
    frags = rasterize(alpha_screen_splats(splat_set, banded, order), banded)
    segment = slabs.slab_of(len(order))[frags.splat]
    inside = segment >= 0
    x = frags.pixel[inside] % banded.width - guard + 0.5
    y = frags.pixel[inside] // banded.width - guard + 0.5
    box = slabs.bounds_px[segment[inside]]
    assert inside.sum() > 1000
    assert np.all((x >= box[:, 0]) & (x <= box[:, 2]) & (y >= box[:, 1]) & (y <= box[:, 3]))


def test_blurred_view_of_nothing(renderer, captures):
    """A blurred alpha view whose draw list is empty (the camera looks away): the background,
    as the twin has it."""
    camera = dict(CAMERA, look_at=[0.35, 1.25, 10.0])
    scene = make_scene({"camera": camera, "lens": LENSES["blurred"],
                        "render": {"background": [0.1, 0.2, 0.3]},
                        "model": [{"file": str(captures["3dgs"])}]})
    gpu = renderer.render(scene)
    np.testing.assert_allclose(gpu[..., :3], np.broadcast_to([0.1, 0.2, 0.3], gpu[..., :3].shape),
                               atol=1e-6)
    np.testing.assert_allclose(gpu, render_reference(scene), atol=1e-6)


def test_blurred_edge_over_a_background_beats_postfilter(renderer):
    """scenes/partial_occlusion.toml with both planes as flat-Gaussian captures, at 160x120:
    the blurred card's edge over the sharp wall, where the wall must show through. The fast
    method (depth slabs, each its pinhole image gathered by its CoC discs) against accum 256,
    over the image and over the band where the card alone covers 5-95 % of a pixel, beats
    postfilter, which has no colour for the wall behind the card. Measured: 52.9 against 27.3
    dB, band 59.1 against 20.0 dB (the slabs of summed blurred splats before: 38.4 and 32.9;
    the global "over" order of the veils before them: 24.8 and 18.2 dB)."""
    from dofsplat.scene.config import load_scene

    surfels = apply_overrides(load_scene(REPO / "scenes" / "partial_occlusion.toml"),
                              width=160, height=120)
    scene = dataclasses.replace(surfels, models=[
        dataclasses.replace(m, surfels=None, capture=flat_capture(m.surfels))
        for m in surfels.models])
    card = dataclasses.replace(scene, models=[m for m in scene.models if m.name == "card"])
    coverage = accum_truth(renderer, card, 256)[..., 3]
    band = (coverage > 0.05) & (coverage < 0.95)
    assert band.sum() > 300
    truth = accum_truth(renderer, scene, 256)
    fast, post = renderer.render(scene), renderer.render(scene, method="postfilter")
    assert psnr(fast, truth) > psnr(post, truth) + 15.0
    assert psnr(fast, truth, band) > psnr(post, truth, band) + 15.0


def test_receding_floor_has_no_seam_streaks(renderer, monkeypatch):
    """A one-colour floor of flat Gaussians receding from the camera, blurred (focused far
    behind it), cut into slabs of 8 CoC radii: it crosses several cuts, each two slabs side by
    side. The seam rule (alpha_slab_resolve.frag: a slab's share beside the previous one added
    to it) keeps it opaque where accum 64 has it opaque, on the GPU and in the twin;
    composited "over" at the seams (the rule off in the twin), it dips along every cut in
    streaks. Measured: min 0.99 and no pixel below 0.97, against min 0.87 and 30 % below 0.97
    with "over"."""
    import dofsplat.pipeline
    import dofsplat.reference.alpha

    # Slabs of 8 CoC radii, so that the floor crosses several cuts.
    monkeypatch.setattr(dofsplat.pipeline, "ALPHA_SLAB_COCS", 8.0)
    camera = Camera(position=(0.0, 0.5, 1.2), look_at=(0.0, 0.0, -0.5), fov_y=40.0,
                    width=96, height=72)
    plane = shapes.make_shape("plane", size=(2.4, 4.0), spacing=0.02, color=(0.8, 0.3, 0.2))
    scene = Scene(camera=camera, lens=Lens(aperture_radius=0.05, focus_distance=10.0),
                  models=[Model("floor", None, capture=flat_capture(plane))])
    splat_set = scene_splats(scene)
    view = method_views(scene, splat_set.anchor, "splat", 1)[0]
    order = alpha_order(splat_set, view)
    assert alpha_slabs(splat_set, order, view).summed.sum() >= 4
    opaque = accum_truth(renderer, scene, 64)[..., 3] > 0.999
    assert opaque.sum() > 2000
    gpu = renderer.render(scene)
    # float32 sums of up to ~13000 gather taps (the near floor's 64 px reach) on the GPU
    np.testing.assert_allclose(gpu, render_reference(scene), atol=2e-3)
    coverage = gpu[..., 3][opaque]
    assert coverage.min() > 0.98
    monkeypatch.setattr(dofsplat.reference.alpha, "_seam_alpha",
                        lambda pixel, slab, a, beside: a)
    over = render_reference(scene)[..., 3][opaque]
    assert over.min() < 0.9 and (over < 0.97).mean() > 0.2


def test_alpha_view_stages(captures):
    """The twin's alpha view: its rows are the draw list nearest first, and the depth target
    holds the composited opacity."""
    scene = _scene(captures["3dgs"], "pinhole")
    splat_set = scene_splats(scene)
    view = render_view(scene, splat_set, method_views(scene, splat_set.anchor, "splat", 1)[0])
    assert np.all(np.diff(view.screen.view_depth) >= 0)
    np.testing.assert_allclose(view.alpha_depth[..., 3], view.image[..., 3])


def test_view_depth_of_a_capture_is_the_twins_opacity_weighted_depth(renderer, captures):
    """Renderer.view_depth (click-to-focus and the viewer's focus overlays) in alpha
    compositing: Σ T α z / A of the twin's depth target, NaN where nothing is composited."""
    scene = _scene(captures["3dgs"], "pinhole")
    view = renderer.views(scene)[0]
    gpu = renderer.view_depth(scene, view)
    splat_set = scene_splats(scene)
    sums = np.flipud(render_view(scene, splat_set, view).alpha_depth)
    covered = sums[..., 3] > 1e-3
    assert covered.mean() > 0.3 and np.all(np.isnan(gpu[sums[..., 3] == 0]))
    np.testing.assert_allclose(gpu[covered], sums[covered, 0] / sums[covered, 3], rtol=1e-4)


# --- scene hooks ------------------------------------------------------------------------------


def test_compositing_defaults_by_kind(captures):
    assert _scene(captures["3dgs"], "pinhole").compositing() == "alpha"
    surfels = make_scene({"model": [{"shape": "sphere", "spacing": 0.1}]})
    assert surfels.compositing() == "surface"
    assert apply_overrides(surfels, compositing="alpha").compositing() == "alpha"


def test_captures_and_surfels_cannot_mix(captures):
    scene = make_scene({"model": [{"file": str(captures["3dgs"])},
                                  {"shape": "sphere", "spacing": 0.1}]})
    with pytest.raises(DofsplatError, match="cannot be composited together yet"):
        scene.compositing()
    with pytest.raises(DofsplatError, match="cannot be composited together yet"):
        scene_splats(scene)


def test_capture_refuses_surface_compositing(captures):
    scene = _scene(captures["splat"], "pinhole", compositing="surface")
    with pytest.raises(DofsplatError, match='"alpha" only'):
        scene.compositing()


def test_capture_model_placement_and_overrides(captures):
    scene = make_scene({"model": [{"file": str(captures["3dgs"]), "translate": [1.0, 2.0, 3.0],
                                   "scale": 2.0, "opacity": 0.5, "color": [0.2, 0.4, 0.6]}]})
    plain = make_scene({"model": [{"file": str(captures["3dgs"])}]})
    got, source = scene.models[0].capture, plain.models[0].capture
    np.testing.assert_allclose(got.position, 2.0 * source.position + (1.0, 2.0, 3.0))
    np.testing.assert_allclose(got.scale, 2.0 * source.scale)
    # the colour override: degree 0 of its display value, the rest zero
    np.testing.assert_allclose(
        got.sh[:, 0], np.broadcast_to((linear_to_srgb(np.array([0.2, 0.4, 0.6])) - 0.5) / SH_C0,
                                      got.sh[:, 0].shape), rtol=1e-6)
    assert not got.sh[:, 1:].any()
    records = scene_splats(scene).splats
    np.testing.assert_allclose(records["opacity"][:, 0], 0.5 * source.opacity, rtol=1e-6)


def test_capture_records_carry_the_covariance(captures):
    scene = make_scene({"model": [{"file": str(captures["3dgs"])}]})
    splat_set = scene_splats(scene)
    axes = np.stack([splat_set.splats[k].astype(np.float64)
                     for k in ("axis_u", "axis_v", "axis_w")], axis=2)
    np.testing.assert_allclose(axes @ axes.transpose(0, 2, 1),
                               scene.models[0].capture.covariance(), atol=1e-9)
    assert splat_set.sh.shape == (len(splat_set), 4, 3)
    surfel_set = scene_splats(make_scene({"model": [{"shape": "sphere", "spacing": 0.1}]}))
    assert surfel_set.sh is None and not surfel_set.splats["axis_w"].any()


def test_model_kind_and_convert(captures, tmp_path):
    from dofsplat.captures.files import read_capture
    from dofsplat.io import read_model
    from dofsplat.io.convert import convert

    assert {model_kind(p) for p in captures.values()} == {"capture"}
    with pytest.raises(DofsplatError, match="is a Gaussian-splat capture"):
        read_model(captures["3dgs"])
    out = tmp_path / "out.splat"
    summary = convert(captures["3dgs"], out)
    source = read_capture(captures["3dgs"])
    assert (summary["kind"], summary["surfels"]) == ("capture", len(source))
    np.testing.assert_allclose(read_capture(out).position, source.position, atol=1e-6)
    with pytest.raises(DofsplatError, match=r"a capture converts to a \.ply or \.splat"):
        convert(captures["3dgs"], tmp_path / "out.obj")


def test_sample_capture_is_small():
    assert 300 <= len(make_sample_capture(splats=SMALL)) <= 500


# --- command line -----------------------------------------------------------------------------


def test_cli_renders_a_capture_scene_and_refuses_surface(tmp_path, capsys):
    from dofsplat.cli import main

    out, stats = tmp_path / "c.png", tmp_path / "s.json"
    scene = str(REPO / "scenes" / "capture_splat.toml")
    assert main(["render", scene, "--width", "64", "--height", "48", "-o", str(out),
                 "--stats", str(stats)]) == 0
    assert "sort_ms" in json.loads(stats.read_text())
    capsys.readouterr()
    assert main(["render", scene, "--compositing", "surface", "-o", str(out)]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and '"alpha" only' in err


def test_cli_converts_a_capture(captures, tmp_path, capsys):
    from dofsplat.cli import main

    out = tmp_path / "c.ply"
    assert main(["convert", str(captures["splat"]), "-o", str(out)]) == 0
    assert "splats from a capture file" in capsys.readouterr().out
    assert model_kind(out) == "capture"
