"""The numerically delicate spots of DESIGN §6: each renders finite output with the documented
behaviour, on the GPU and (where it is cheap) in the NumPy reference."""

import dataclasses
import functools
import math
import resource
import time

import numpy as np
import pytest
from compare import assert_images_match, cutoff_fragment_weight, first_view, view_band
from conftest import CARD_OVER_WALL, make_scene, psnr
from scipy.ndimage import binary_erosion

from dofsplat.cli import main as cli_main
from dofsplat.constants import EMPTY_COVERAGE, OPAQUE_BLURRED_LAYERS, PINHOLE_LAYERS
from dofsplat.errors import DofsplatError
from dofsplat.gl import passes as passes_module
from dofsplat.gl import renderer as renderer_module
from dofsplat.gl.geometry import SplatGeometry
from dofsplat.reference import rasterize, render_reference, render_view
from dofsplat.reference.render import screen_splats
from dofsplat.scene import Model, RenderSettings, Scene
from dofsplat.scene.camera import Camera, Lens
from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene
from dofsplat.splats import scene_splats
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


#: GPU render vs render_reference, per pixel (tests/compare.py, the tolerances of
#: tests/test_twin.py): float32 rounding outside the silhouette band of the reference's view
#: (1 px about its layers' coverage and depth discontinuities), up to TIES cutoff ties inside
#: surfaces (each within one cutoff fragment's weight; measured 0-3 pixels on these 48x36
#: views, up to 9e-4), and inside the band the bound each test had for the whole image.
SILHOUETTE_PX, TIES, TOL = 1, 5, 1e-4


def _render_matches_reference(renderer, scene, band_tol: float, what: str = "",
                              max_band_fraction: float = 0.5):
    """The GPU render against render_reference; returns the GPU image."""
    gpu = renderer.render(scene)
    view = first_view(scene)
    assert_images_match(gpu, render_reference(scene), view_band(view, k=SILHOUETTE_PX, flip=True),
                        tol=TOL, band_tol=band_tol, ties=TIES,
                        tie_tol=1.01 * cutoff_fragment_weight(view.screen), what=what,
                        max_band_fraction=max_band_fraction)
    return gpu


def test_huge_aperture_matches_reference(renderer):
    # Measured: at most 5e-4 outside the band (one tie), 1.3e-3 inside it.
    _render_matches_reference(renderer, _small(aperture_radius=50.0, focus_distance=2.0),
                              band_tol=0.02)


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
        image = _finite(_render_matches_reference(renderer, scene, band_tol=0.05))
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
        # The band: the plane's edges, and at 80 deg its receding, blurred coverage steps across
        # much of the view (measured 55 %); the errors are <= 7e-6 everywhere.
        _finite(_render_matches_reference(renderer, scene, band_tol=0.05, max_band_fraction=0.6,
                                          what=f"{angle_deg} deg {lens}"))


def test_sub_pixel_and_larger_than_screen_splats(renderer):
    # ~0.015 px surfels, far away, in a plane 9 px wide (its centre pixels are whole)
    tiny = _plane_model(z=-30.0, size=6.0, spacing=0.01)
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
    view = renderer.view_layers(scene, renderer.views(scene)[0])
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


# --- epsilon: the same-surface depth range (render.depth_range_scale) -------------------------

#: A sphere alone (nothing behind it), 64x48: its disc on screen is a receding surface, r = 17 px.
SPHERE = {
    "camera": {"position": [0.0, 0.0, 2.0], "look_at": [0.0, 0.0, 0.0], "fov_y": 40.0,
               "width": 64, "height": 48},
    "model": [{"shape": "sphere", "radius": 0.5, "spacing": 0.02, "pattern": "checker",
               "color": [0.9, 0.3, 0.2], "color2": [0.2, 0.3, 0.9]}],
}
BLURRED = {"aperture_radius": 0.1, "focus_distance": 2.0}


def _matches_reference(renderer, scene):
    """The GPU image (rows top to bottom), checked against the NumPy reference with the image
    tolerances of tests/test_twin.py (outside the band measured <= 1.6e-6 but for 1-3 cutoff
    ties on the card views, <= 9.4e-4; inside it <= 8e-4)."""
    frame = renderer.views(scene)[0]
    gpu = renderer.view_layers(scene, frame).image
    ref = render_view(scene, scene_splats(scene), frame)
    assert_images_match(gpu, ref.image, view_band(ref, k=SILHOUETTE_PX), tol=TOL, band_tol=0.1,
                        ties=TIES, tie_tol=1.01 * cutoff_fragment_weight(ref.screen))
    return np.flipud(gpu).astype(np.float32)


@pytest.mark.parametrize("lens", [{}, BLURRED], ids=["pinhole", "blurred"])
def test_tiny_depth_range_splits_a_sphere_into_see_through_layers(renderer, lens):
    """epsilon far below the depth spread of neighbouring splats (scale 1e-3: ~3e-5 scene units
    against ~1e-2 between neighbours on the sphere's flanks) keeps in each layer only the
    fragments within 2 epsilon of the nearest one: a sliver of the coverage, too thin to be
    merged with the next. The last layer is unbounded (dofsplat.pipeline.unbounded_last_layer)
    and takes every fragment the slivers left, so the sphere stays covered: pinhole (two
    layers) 1.00 -> 0.93 (0.99 while the kernels' whole 3-sigma tails bounded the layer;
    LAYER_BOUND_SIGMA = 2 makes the slivers thinner still), blurred (three) 0.995 -> 0.98 (with
    four bounded layers, before OPAQUE_BLURRED_LAYERS, they ran out on slivers and the sphere
    all but vanished: 0.04). With render.layers = 1
    the single layer is bounded by the discs and thresholded at OPAQUE_COVERAGE: holes where a
    sliver stays under it
    (1.00 -> 0.77). Finite throughout, and the GPU agrees with the reference (the layer bounds
    are float32, see visibility.frag)."""
    scene = dataclasses.replace(make_scene(SPHERE), lens=Lens(**lens))
    yy, xx = np.mgrid[0:48, 0:64]
    inside = np.hypot(xx + 0.5 - 32, yy + 0.5 - 24) < 12
    default = _finite(_matches_reference(renderer, scene))
    tiny = _finite(_matches_reference(renderer, apply_overrides(scene, depth_range_scale=1e-3)))
    assert default[inside, 3].mean() > 0.99
    assert tiny[inside, 3].mean() > 0.9
    renderer.render(apply_overrides(scene, depth_range_scale=1e-3))
    # every layer spent, the bounded ones on slivers
    assert renderer.stats["layers"] == (OPAQUE_BLURRED_LAYERS if lens else PINHOLE_LAYERS)
    if not lens:
        single = _finite(_matches_reference(renderer, apply_overrides(
            scene, depth_range_scale=1e-3, layers=1)))
        assert 0.5 < single[inside, 3].mean() < 0.9


@pytest.mark.parametrize("lens", [{}, BLURRED], ids=["pinhole", "blurred"])
def test_huge_depth_range_merges_the_card_with_the_wall(renderer, lens):
    """epsilon far above the 1-unit gap between the card and the wall (scale 1e3: ~30 units)
    puts both into one layer: where they overlap the pixel is the sum rho-weighted mean of the
    two surfaces, sum(rho c) / sum(rho) over both, about the average of their colours (each
    covers the pixel with sum rho ~ 1), instead of the card occluding the wall. Measured: that
    mean to 1e-6, the plain average of the card alone and the wall alone to 0.01, the card
    alone off by up to 0.34; the blurred card's fringe is no longer a layer of its own."""
    # The merge alone: without the lens-visibility weight, which would take the light of the
    # wall hidden behind the blurred card from the sum (tests/test_lens_visibility.py).
    scene = apply_overrides(_small(**lens), lens_visibility=False)
    card = dataclasses.replace(scene, models=scene.models[:1])
    wall = dataclasses.replace(scene, models=scene.models[1:])
    card_alone, wall_alone = renderer.render(card), renderer.render(wall)
    inside = binary_erosion(card_alone[..., 3] > 0.95, iterations=3)  # 3 px inside the card
    assert inside.sum() > 200

    default = _finite(_matches_reference(renderer, scene))
    assert np.abs(default[inside, :3] - card_alone[inside, :3]).max() < 0.01  # the card occludes

    huge = apply_overrides(scene, depth_range_scale=1e3)
    merged = _finite(_matches_reference(renderer, huge))
    # one layer takes both surfaces (a pinhole view's unbounded second layer stays empty)
    layers = renderer.view_layers(huge, renderer.views(huge)[0]).depth_opacity_ranges
    assert len(layers) == (1 if lens else PINHOLE_LAYERS)
    assert all(d[..., 3].max() < EMPTY_COVERAGE for d in layers[1:])
    sums = []
    for part in (card, wall):
        part = apply_overrides(part, depth_range_scale=1e3)
        sums.append(sum(renderer.view_layers(part, renderer.views(part)[0]).color_weights))
    both = np.flipud(sums[0] + sums[1])[inside]
    assert np.abs(merged[inside, :3] - both[:, :3] / both[:, 3:]).max() < 1e-4
    average = 0.5 * (card_alone[inside, :3] + wall_alone[inside, :3])
    assert np.abs(merged[inside, :3] - average).max() < 0.02
    assert np.abs(merged[inside, :3] - card_alone[inside, :3]).max() > 0.2
    assert merged[inside, 3].min() > 0.99
    # A range beyond the depth bounds' reach (4 far) merges the same, rather than losing the layer.
    beyond = _finite(_matches_reference(renderer, apply_overrides(scene, depth_range_scale=1e9)))
    assert np.abs(beyond - merged).max() < 1e-5


@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_depth_range_scale_must_be_finite_and_positive(tmp_path, capsys, value):
    """0 (no range: nothing is one surface), inf (everything is) and the like are refused with
    one line naming the key, from a scene file, an override and the command line."""
    text = "nan" if math.isnan(value) else "inf" if math.isinf(value) else repr(value)
    data = {**CARD_OVER_WALL, "render": {"depth_range_scale": value}}
    with pytest.raises(DofsplatError, match=r"'render\.depth_range_scale' must be"):
        make_scene(data)
    with pytest.raises(DofsplatError, match=r"'depth_range_scale' must be"):
        apply_overrides(_small(), depth_range_scale=value)
    scene_file = tmp_path / "one.toml"
    scene_file.write_text('[[model]]\nshape = "plane"\nspacing = 0.1\n')
    out = tmp_path / "out.png"
    code = cli_main(["render", str(scene_file), "-o", str(out), "--depth-range-scale", text])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and not out.exists()
    assert len(lines) == 1 and "'depth_range_scale' must be" in lines[0], lines


# --- float16 vs float32 accumulation (render.accumulation_precision) -----------------------

#: Unit roundoff of float16 under truncation, which is how llvmpipe rounds a blend result into an
#: RGBA16F target (200 values summing to 5.08 accumulate to 4.89 there; round to nearest would
#: give 5.10). GL leaves that rounding to the implementation; round to nearest has half of this.
HALF_ROUNDOFF = 2.0**-10
HALF_SCENES = {
    "card pinhole": {},
    "card blurred": {"lens": Lens(aperture_radius=0.1, focus_distance=2.0)},
    "card blurred near": {"lens": Lens(aperture_radius=0.15, focus_distance=3.0)},
    "default scene": {"path": DEFAULT_SCENE_PATH},
}


@pytest.mark.parametrize("name", HALF_SCENES)
def test_float16_accumulation_stays_within_half_precision_of_float32(renderer, name):
    """float16 stores the layers' (sum rho c, sum rho) in RGBA16F instead of RGBA32F; the
    (sum rho z, sum rho opacity, sum rho range, sum rho) target stays float32, so the layer
    structure (bounds, presence, merges, mean depths) is bit-identical and only colour and
    coverage round. GPU float16 is compared with GPU float32 (the same fragments, so the
    difference is the storage alone; the reference, exact sums, cannot model a rounding GL
    leaves to the implementation). A pixel that sums n fragments has each sum within
    gamma_n = n u / (1 - n u) of its exact value (u = HALF_ROUNDOFF), its colour ratio within
    2 gamma_n and its coverage within gamma_n: |difference| <= 3 gamma_n per pixel, n counted
    over the pixel's fragments in all layers (the reference's rasteriser). Measured: at most
    0.6 gamma_n with u = 2^-11 (0.3 of this bound), 53-66 dB PSNR, largest difference 0.033 on
    the default scene (160x120, up to 626 fragments a pixel), 0.003-0.006 on the cards."""
    case = HALF_SCENES[name]
    if "path" in case:
        scene = apply_overrides(load_scene(case["path"]), width=160, height=120)
    else:
        scene = dataclasses.replace(make_scene(CARD_OVER_WALL), lens=case.get("lens", Lens()))
    half = apply_overrides(scene, accumulation_precision="float16")
    frame = renderer.views(scene)[0]
    full_view, half_view = renderer.view_layers(scene, frame), renderer.view_layers(half, frame)
    assert len(half_view.layer_depths) == len(full_view.layer_depths)
    for name_ in ("layer_depths", "depth_opacity_ranges"):
        for a, b in zip(getattr(full_view, name_), getattr(half_view, name_), strict=True):
            assert np.array_equal(a, b), name_
    full, half_image = full_view.image, _finite(half_view.image)
    assert psnr(full, half_image) > 40.0

    frags = rasterize(screen_splats(scene_splats(scene), frame), frame)
    n = np.bincount(frags.pixel, minlength=frame.width * frame.height)
    n = n.reshape(frame.height, frame.width)
    assert n.max() * HALF_ROUNDOFF < 1  # the bound below means something
    gamma = n * HALF_ROUNDOFF / (1 - n * HALF_ROUNDOFF)
    err = np.abs(full - half_image).max(axis=2)
    assert np.all(err <= 3 * gamma + 1e-6), float((err - 3 * gamma).max())


def test_float16_loses_a_faint_veil_of_tiny_fragments_without_blow_up(renderer):
    """float16's limit: a blend result truncates below 2^-10 of the running sum, and a fragment
    under its smallest step (6e-8) adds nothing at all. An enormous blur (CoC 600 px over a 24 px
    view) without LOD spreads 10^4 splats into fragments of rho ~3e-8 that float32 sums to a
    veil of coverage 2.7e-4; in float16 every sum stays 0 while the float32 target still counts
    the pixel as covered, and the resolve shows nothing there rather than dividing 0 by 0. At a
    CoC of 371 px the float16 veil is 0.00012 against 0.00072. (With LOD, 49 coarse nodes carry
    the same coverage in 200x larger fragments, which float16 keeps to 1 %.)"""
    plane = _plane_model(z=0.0, size=1.0, spacing=0.01)
    scene = apply_overrides(_scene_of(plane, aperture_radius=48.5), width=24, height=18, lod=False)
    veil = _finite(renderer.render(scene))
    assert 1e-4 < veil[..., 3].max() < 1e-3
    half = apply_overrides(scene, accumulation_precision="float16")
    view = renderer.view_layers(half, renderer.views(half)[0])
    assert all(cw[..., 3].max() == 0.0 for cw in view.color_weights)
    assert any(dor[..., 3].min() > 1e-4 for dor in view.depth_opacity_ranges)
    assert _finite(np.flipud(view.image).astype(np.float32))[..., 3].max() == 0.0


# --- 10^7 surfels --------------------------------------------------------------------------


@pytest.mark.parametrize("lod", [False, True], ids=["level 0", "LOD"])
def test_splats_split_over_several_buffers_render_the_same(renderer, monkeypatch, lod):
    """Past MAX_BUFFER_BYTES (2 GiB: llvmpipe crashes fetching a vertex beyond it) the records
    are split over several GL buffers, each drawn with its share of the draw list. With buffers
    of ~100 records (dozens of them, both models split across buffers) every pass gives the
    same result as one buffer: the blurred view with its layers, accum's lens samples, and
    the setup stage's captured outputs. The setup pass's output buffers (below
    MAX_BUFFER_BYTES too, SETUP_ROWS_PER_BUFFER rows each) are split as well, at ~100 rows."""
    scene = apply_overrides(_small(aperture_radius=0.1, focus_distance=2.0), lod=lod)
    whole = {m: renderer.render(scene, method=m, samples=4) for m in ("splat", "accum")}
    whole_setup = renderer.setup(scene, renderer.views(scene)[0])
    renderer.release()
    small = functools.partial(SplatGeometry, max_buffer_bytes=100 * 60 + 7)
    monkeypatch.setattr(renderer_module, "SplatGeometry", small)
    monkeypatch.setattr(passes_module, "SETUP_ROWS_PER_BUFFER", 97)
    try:
        split = {m: renderer.render(scene, method=m, samples=4) for m in ("splat", "accum")}
        assert renderer._geometry.chunks > 40
        assert len(renderer.setup_pass.buffers) > 40
        split_setup = renderer.setup(scene, renderer.views(scene)[0])
    finally:
        renderer.release()  # the next test uploads into the usual single buffer again
    for method, image in whole.items():
        np.testing.assert_array_equal(split[method], image, err_msg=method)
    for name in ("center_px", "amplitude", "depth_range", "visible"):
        np.testing.assert_array_equal(getattr(split_setup, name), getattr(whole_setup, name))


def test_ten_million_surfels_render_without_crash(renderer):
    """10^7 surfels: a 3163 x 3163 grid plane that fills a 64 x 48 view, LOD off, its area
    weights the grid's own (spacing^2, a partition of unity: dofsplat.surfels.area_weights'
    16-neighbour iteration would take longer than the render). The frame is covered (alpha 1
    everywhere) in the plane's colour. What 10^7 needs and costs here (llvmpipe, 2 cores):
    records and GL buffers stay below 2 GiB each (MAX_BUFFER_BYTES; 600 MB at 10^7, a second
    buffer past 3.6e7 splats); records are built in batches and the statistics read the
    positions in batches, so the peak is the data itself, 0.6 GB of surfels, 0.6 GB of records
    and llvmpipe's 0.6 GB copy, plus ~2 GB that llvmpipe holds binning the frame's 2 x 10^7
    triangles: ~4 GB peak resident in a fresh process, 35-60 s for this test (the frame
    20-40 s, three passes of 7e7 fragments: the pinhole view's two visibility passes and one
    accumulation). With LOD the hierarchy build adds 31 s and a
    5.4 GB peak (1.33e7 nodes) the first time, then reloads from its cache."""
    side = 3163
    spacing = 2.2 / side  # x, y in [-1.1, 1.1]: 4 px beyond the view's sides, edge fringe unseen
    grid = (np.arange(side) + 0.5) * spacing - 1.1
    position = np.zeros((side * side, 3))
    position[:, 0] = np.tile(grid, side)
    position[:, 1] = np.repeat(grid, side)
    count = len(position)
    normal = np.zeros((count, 3), np.float32)
    normal[:, 2] = 1.0
    surfels = Surfels(position, normal, np.full(count, spacing), np.full((count, 3), 0.6),
                      area=np.full(count, spacing**2))
    del position, normal
    scene = Scene(camera=Camera(position=(0.0, 0.0, 2.0), look_at=(0.0, 0.0, 0.0), width=64,
                                height=48),
                  render=RenderSettings(lod=False), models=[Model("plane", surfels)])
    start = time.perf_counter()
    try:
        image = _finite(renderer.render(scene))
        stats = dict(renderer.stats)
    finally:
        renderer.release()  # 1.8 GB of splats and GL buffers are not kept for later tests
    elapsed = time.perf_counter() - start
    peak_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # kB -> GiB
    print(f"10^7 surfels: {elapsed:.1f} s, frame {stats['frame_ms'] / 1e3:.1f} s, "
          f"peak resident {peak_gb:.2f} GiB")
    assert stats["surfels"] == stats["splats"] == count >= 10**7
    assert image[..., 3].min() > 0.999
    np.testing.assert_allclose(image[..., :3], 0.6, atol=1e-3)
    assert peak_gb < 8.0

