"""Method "postfilter" (the image-space DOF baseline): GPU vs its NumPy twin, and its properties.

Tolerances. On identical inputs the GPU pass (float32) and the twin (float64) differ only by
rounding: each output is a weighted mean of at most ~13k float32 terms (the 64 px cap), so
agreement to 2e-5 of full scale is expected (measured: <= 5e-7 typical, 9e-6 at the cap); the soft
1-px disc edge makes every weight continuous in the CoC radius and the distance, so no tap flips
between in and out. End to end the pinhole layer buffers themselves may differ at a few
silhouette pixels (a fringe fragment on the other side of a tie, tests/test_twin.py); the blur
spreads such a difference over a disc but divides it by the disc's area, hence the looser band.
"""

import dataclasses
import math

import numpy as np
import pytest
from compare import assert_images_match, first_view, view_band
from conftest import CARD_OVER_WALL, make_scene

from dofsplat.constants import POSTFILTER_MAX_RADIUS_PX
from dofsplat.gl.passes import LayerTargets, read_texture
from dofsplat.gl.postfilter import POSTFILTER_TILE_PX, PostfilterPass
from dofsplat.pipeline import method_views
from dofsplat.reference import ReferenceView, render_reference, render_view
from dofsplat.reference.postfilter import disc_area, postfilter_coc, postfilter_pass
from dofsplat.scene.camera import Lens
from dofsplat.splats import scene_splats
from dofsplat.view import View, make_view

PASS_ATOL = 2e-5
INF = math.inf

LENSES = {
    "near_focus": Lens(aperture_radius=0.15, focus_distance=3.0),
    "card_focus": Lens(aperture_radius=0.3, focus_distance=2.0),
    "infinite_focus": Lens(aperture_radius=0.1, focus_distance=INF),
    "huge_aperture": Lens(aperture_radius=1e3, focus_distance=2.0),
}


def _card_scene(lens: Lens, width: int = 64, height: int = 48):
    camera = {**CARD_OVER_WALL["camera"], "width": width, "height": height}
    return dataclasses.replace(make_scene({**CARD_OVER_WALL, "camera": camera}), lens=lens)


def _frame(width: int, height: int) -> View:
    """A pinhole frame of the given size (the postfilter only uses its size and eta)."""
    scene = make_scene({"camera": {"width": width, "height": height}})
    return make_view(scene, np.zeros(3), with_coc=False)


def _layer(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Layer sums of an opaque surface at ``depth`` (H, W); inf = no surface."""
    present = np.isfinite(depth)
    cw = np.zeros((*depth.shape, 4))
    dor = np.zeros((*depth.shape, 4))
    cw[..., 3] = present
    dor[..., 0] = np.where(present, depth, 0.0)
    dor[..., 1] = present
    return cw, dor


def _pinhole_view(scene) -> tuple[View, ReferenceView]:
    """The reference's pinhole view of ``scene`` as method "postfilter" renders it (NumPy only:
    the same frame as the renderer's, from the same anchor)."""
    splat_set = scene_splats(scene)
    frame = method_views(scene, splat_set.anchor, "postfilter", 1)[0]
    return frame, render_view(scene, splat_set, frame)


@pytest.fixture(scope="module")
def postfilter(renderer) -> PostfilterPass:
    with renderer.ctx:
        return PostfilterPass(renderer.ctx)


def _gpu(renderer, postfilter, image, cw, dor, frame: View, lens: Lens) -> np.ndarray:
    """The GPU pass on the given arrays (GL orientation), read back as (H, W, 4). Runs with the
    renderer's context current, as the Renderer's own methods do (GL calls go to the current
    context, which a Renderer call does not leave set)."""
    ctx, size = renderer.ctx, (frame.width, frame.height)
    with ctx:
        targets = LayerTargets(ctx, size)
        layer = targets[0]
        layer.color_weight.write(np.ascontiguousarray(cw, np.float32).tobytes())
        layer.depth_opacity_range.write(np.ascontiguousarray(dor, np.float32).tobytes())
        tex = ctx.texture(size, 4, np.ascontiguousarray(image, np.float32).tobytes(), dtype="f4")
        try:
            return read_texture(postfilter.run(tex, layer, frame, lens)).astype(np.float64)
        finally:
            tex.release()
            targets.release()


def _both(renderer, postfilter, image, cw, dor, frame, lens) -> tuple[np.ndarray, np.ndarray]:
    """GPU and twin outputs on the same (float32-rounded) inputs; asserts they agree."""
    image, cw, dor = (np.asarray(a, np.float32).astype(np.float64) for a in (image, cw, dor))
    gpu = _gpu(renderer, postfilter, image, cw, dor, frame, lens)
    ref = postfilter_pass(image, cw, dor, frame, lens)
    assert np.isfinite(gpu).all()
    np.testing.assert_allclose(gpu, ref, rtol=0, atol=PASS_ATOL)
    return gpu, ref


# --- GPU vs twin ----------------------------------------------------------------------------
@pytest.mark.parametrize("lens_name", LENSES)
def test_pass_matches_twin_on_same_inputs(renderer, postfilter, lens_name):
    """The pass alone, fed the reference's own pinhole buffers: only rounding may differ."""
    lens = LENSES[lens_name]
    scene = _card_scene(lens)
    frame, view = _pinhole_view(scene)
    cw, dor = view.color_weights[0], view.depth_opacity_ranges[0]
    _, ref = _both(renderer, postfilter, view.image, cw, dor, frame, lens)
    assert np.abs(ref - view.image).max() > 0.05  # it did blur: the comparison means something


@pytest.mark.parametrize("lens_name", LENSES)
def test_render_matches_reference(renderer, lens_name):
    scene = _card_scene(LENSES[lens_name])
    gpu = renderer.render(scene, method="postfilter")
    ref = render_reference(scene, method="postfilter")
    pinhole = render_reference(dataclasses.replace(scene, lens=Lens()), method="postfilter")
    assert np.isfinite(gpu).all()
    assert np.abs(ref - pinhole).max() > 0.05
    # Outside the silhouette band of the pinhole view (1 px about its layers' coverage and
    # depth discontinuities) the pinhole images agree to float32 rounding (tests/test_twin.py);
    # a band pixel's difference (<= 1.7e-4 there) reaches pixels outside the band only through
    # the blur, divided by a disc's area: 1e-4, the pass's own 2e-5 with a margin (measured
    # <= 8e-6). Inside the band: 0.02, the old whole-image bound (measured <= 7.5e-6).
    band = view_band(first_view(scene, "postfilter"), k=1, flip=True)
    assert_images_match(gpu, ref, band, tol=1e-4, band_tol=0.02, what=lens_name)


# --- Properties -----------------------------------------------------------------------------
def test_constant_image_stays_constant(renderer, postfilter):
    """A weighted mean of equal values is that value, whatever the depths and weights."""
    lens = LENSES["card_focus"]
    scene = _card_scene(lens)
    frame, view = _pinhole_view(scene)
    image = np.broadcast_to([0.3, 0.6, 0.9, 1.0], view.image.shape)
    gpu, ref = _both(renderer, postfilter, image, view.color_weights[0],
                     view.depth_opacity_ranges[0], frame, lens)
    np.testing.assert_allclose(ref, image, atol=1e-12)
    np.testing.assert_allclose(gpu, image, atol=1e-5)  # float32 sums of up to ~13k terms


def test_tile_windows_lose_no_neighbour(renderer, postfilter):
    """The GPU bounds each pixel's loop by its tile's window; the twin loops over one global
    window. Scattered blurred pixels (radius 2 px to the 64 px cap) over a sharp plane put
    discs that end just across tile borders everywhere: any neighbour the tiles miss shows."""
    rng = np.random.default_rng(7)
    frame = _frame(80, 48)
    lens = Lens(aperture_radius=0.3, focus_distance=4.0)
    z = np.full((48, 80), 4.0)
    near = rng.random((48, 80)) < 0.01
    z[near] = rng.uniform(0.2, 2.0, near.sum())
    cw, dor = _layer(z)
    _, radius = postfilter_coc(cw, dor, frame, lens)
    assert radius.max() == POSTFILTER_MAX_RADIUS_PX and np.median(radius[near]) < 30.0
    image = np.concatenate([rng.random((48, 80, 3)), np.ones((48, 80, 1))], axis=2)
    image[near, :3] *= 10.0  # bright, so that a missed contribution is large
    _both(renderer, postfilter, image, cw, dor, frame, lens)


#: The farthest tile (along an axis) that a disc of radius <= the cap reaches, counted here
#: independently of the pass's own POSTFILTER_TILE_REACH: tiles n apart are (n-1)*TILE+1 px apart.
FARTHEST_TILE = max(n for n in range(1, 64)
                    if (n - 1) * POSTFILTER_TILE_PX + 1 - 0.25 <= POSTFILTER_MAX_RADIUS_PX)


@pytest.mark.parametrize("tiles", [(1, 0), (2, 0), (3, 0), (FARTHEST_TILE, 0), (1, 1), (2, 2)])
def test_disc_reaches_across_tiles_to_its_edge(renderer, postfilter, tiles):
    """A blurred pixel in the corner of tile (0, 0) whose disc ends a quarter pixel beyond the
    nearest pixel of tile ``tiles``: that pixel must get exactly its edge weight (cover 1/4)."""
    width, height = 80, 48
    frame = _frame(width, height)
    tx, ty = tiles
    gap = np.array([max(t - 1, 0) * POSTFILTER_TILE_PX + min(t, 1) for t in tiles], float)
    radius = float(np.hypot(*gap)) - 0.25
    lens = Lens(aperture_radius=radius / frame.eta, focus_distance=1.0)
    z = np.ones((height, width))
    z[15, 15] = 0.5  # R = eta * a * |2 - 1| = radius; the plane at z = 1 is sharp
    image = np.zeros((height, width, 4))
    image[..., 3] = 1.0
    image[15, 15, :3] = 1000.0
    cw, dor = _layer(z)
    gpu = _gpu(renderer, postfilter, image, cw, dor, frame, lens)
    edge = 0.25 / disc_area(radius)
    target = (15 + int(gap[1]), 15 + int(gap[0]))
    assert gpu[target][0] == pytest.approx(1000.0 * edge / (1.0 + edge), rel=1e-4)
    beyond = (target[0] + (ty > 0), target[1] + (tx > 0))
    assert gpu[beyond][0] == 0.0


def _bright_pixel(size: int = 48, energy: float = 100.0) -> np.ndarray:
    image = np.zeros((size, size, 4))
    image[..., 3] = 1.0
    image[size // 2, size // 2, :3] = energy
    return image


@pytest.mark.parametrize(("pixel_depth", "depth", "focus", "tolerance"), [
    (2.0, 2.0, 1.0, 1e-5),  # one plane: the weighted means conserve energy exactly
    (1.5, 20.0, 1.0, 0.02),  # in front of a more blurred plane: the disc weights conserve it
])
def test_isolated_bright_pixel_keeps_its_energy(renderer, postfilter, pixel_depth, depth,
                                                focus, tolerance):
    image = _bright_pixel()
    frame = _frame(48, 48)
    lens = Lens(aperture_radius=0.3, focus_distance=focus)
    z = np.full(image.shape[:2], depth)
    z[24, 24] = pixel_depth
    cw, dor = _layer(z)
    _, radius = postfilter_coc(cw, dor, frame, lens)
    assert radius[24, 24] > 5.0  # blurred well beyond the pixel, inside the image
    for out in _both(renderer, postfilter, image, cw, dor, frame, lens):
        assert out[..., 0].sum() == pytest.approx(100.0, rel=tolerance)
        assert out[24, 24, 0] < 1.0  # spread out, not kept in the pixel
        assert out[24, 24 + 4, 0] > 0.1  # over the disc
        np.testing.assert_allclose(out[..., 3], 1.0, atol=1e-6)  # alpha: a mean of ones


def test_pinhole_lens_returns_input(renderer, postfilter):
    """Aperture 0: every disc is its own pixel (radius 1/2), so the image passes unchanged."""
    scene = _card_scene(Lens())
    frame, view = _pinhole_view(scene)
    gpu, ref = _both(renderer, postfilter, view.image, view.color_weights[0],
                     view.depth_opacity_ranges[0], frame, Lens())
    image = np.asarray(view.image, np.float32)
    np.testing.assert_allclose(ref, image, atol=1e-12)
    np.testing.assert_allclose(gpu, image, atol=1e-6)
    splat = renderer.render(scene, method="splat")
    np.testing.assert_allclose(renderer.render(scene, method="postfilter"), splat, atol=1e-6)


def test_infinite_focus_keeps_the_empty_background_sharp(renderer, postfilter):
    """Focus at infinity: empty pixels (at infinite depth) have no CoC; a near surface does."""
    frame = _frame(48, 32)
    lens = Lens(aperture_radius=0.1, focus_distance=INF)
    z = np.full((32, 48), INF)
    z[:, 24:] = 2.0  # radius eta * a / 2 ~ 2.2 px
    rng = np.random.default_rng(1)
    image = np.concatenate([rng.random((32, 48, 3)), np.ones((32, 48, 1))], axis=2)
    cw, dor = _layer(z)
    _, radius = postfilter_coc(cw, dor, frame, lens)
    assert radius[0, 0] == 0.5 and 2.0 < radius[0, 30] < 3.0
    for out in _both(renderer, postfilter, image, cw, dor, frame, lens):
        # Beyond the surface's reach (radius + 1/2 px) the background is untouched ...
        np.testing.assert_allclose(out[:, :21], image[:, :21], atol=1e-6)
        # ... and the surface is blurred.
        assert np.abs(out[:, 27:] - image[:, 27:]).max() > 0.1


def test_huge_aperture_is_capped_and_finite(renderer, postfilter):
    lens = LENSES["huge_aperture"]
    scene = _card_scene(lens, 32, 24)
    frame, view = _pinhole_view(scene)
    cw, dor = view.color_weights[0], view.depth_opacity_ranges[0]
    _, radius = postfilter_coc(cw, dor, frame, lens)
    assert radius.max() == POSTFILTER_MAX_RADIUS_PX
    gpu, _ = _both(renderer, postfilter, view.image, cw, dor, frame, lens)
    # Weighted means: inside the input's range.
    assert gpu.min() >= view.image.min() - 1e-6 and gpu.max() <= view.image.max() + 1e-6


def test_sharp_foreground_does_not_take_the_blurred_background(renderer, postfilter):
    """The depth rule: a background neighbour (behind) uses min(R_j, R_i), so it cannot smear
    over an in-focus foreground; a blurred foreground still spreads over a sharp background."""
    frame = _frame(48, 32)
    stripes = (np.arange(48) // 3 % 2).astype(float)
    image = np.zeros((32, 48, 4))
    image[..., :3] = stripes[None, :, None]
    image[..., 3] = 1.0
    fg_color = np.array([0.2, 0.9, 0.3, 1.0])
    image[10:22, 18:30] = fg_color
    z = np.full((32, 48), 20.0)
    z[10:22, 18:30] = 2.0

    # In focus on the foreground: background radius ~ 9 px.
    lens = Lens(aperture_radius=0.5, focus_distance=2.0)
    cw, dor = _layer(z)
    _, radius = postfilter_coc(cw, dor, frame, lens)
    assert radius[10:22, 18:30].max() == 0.5 and radius[0, 0] > 8.0
    for out in _both(renderer, postfilter, image, cw, dor, frame, lens):
        np.testing.assert_allclose(out[10:22, 18:30], np.broadcast_to(fg_color, (12, 12, 4)),
                                   atol=1e-6)
        assert np.abs(out[10:22, 14:18] - image[10:22, 14:18]).max() > 0.2  # bg is blurred

    # In focus on the background: the foreground's disc (~9 px) covers background pixels.
    lens = Lens(aperture_radius=0.5, focus_distance=20.0)
    for out in _both(renderer, postfilter, image, cw, dor, frame, lens):
        np.testing.assert_allclose(out[:, :6], image[:, :6], atol=1e-6)  # out of its reach
        assert np.abs(out[12:20, 15, 0] - image[12:20, 15, 0]).min() > 0.1  # fg red 0.2 vs 1
