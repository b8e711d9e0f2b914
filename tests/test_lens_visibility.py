"""The lens-visibility weight of hidden splats (render.lens_visibility): its rule on synthetic
pinhole layers, the GPU against its NumPy twin, and what it does against accum's lens samples."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import CARD_OVER_WALL, make_scene, psnr
from truth import accum_truth

import dofsplat.pipeline
from dofsplat.constants import LENS_VISIBILITY_RAMP_PX
from dofsplat.errors import DofsplatError
from dofsplat.gl.passes import read_texture
from dofsplat.pipeline import uses_lens_visibility
from dofsplat.reference.lens_visibility import PinholeFront, disc_taps, lens_visibility_pass
from dofsplat.reference.render import render_view
from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene
from dofsplat.splats import scene_splats


def _front(coverage: np.ndarray, depth: np.ndarray, merge_range: float = 0.0,
           opacity: float = 1.0) -> PinholeFront:
    return PinholeFront(coverage, depth, np.full(depth.shape, merge_range),
                        np.full(depth.shape, opacity))


#: The focus at depth 2, 100 px of CoC per unit of 1/z: depth 8 -> rho -37.5, 4 -> -25,
#: 4.5 -> -27.8, 1.5 -> +16.7, 1 -> +50 (in front of the focus). A CoC of |rho| px spans
#: |rho| z / 1e4 in scene units: far below the gaps of the deeper rule's tests.
SYNTHETIC_VIEW = SimpleNamespace(coc_per_inverse_depth=100.0, inverse_focus=0.5, near=0.1,
                                 eta=1e4)


def test_rule_on_synthetic_pinhole_layers():
    view = SYNTHETIC_VIEW
    # The pinhole front layer, fully covering: depth 4 left of x = 60, 8 up to x = 100, then 1.
    coverage = np.ones((80, 120))
    depth = np.full((80, 120), 8.0)
    depth[:, :60] = 4.0
    depth[:, 100:] = 1.0
    centres = [(20, 40), (57, 40), (90, 40), (110, 40), (110, 40), (110, 40), (20, 40)]
    splats = SimpleNamespace(center_px=np.array(centres, float),
                             view_depth=np.array([8.0, 8.0, 8.0, 2.0, 8.0, 1.5, 4.5]))
    weight = lens_visibility_pass(splats, view, _front(coverage, depth))
    deep, edge, seen, in_focus, across, blurred_less, close_behind = weight
    assert deep == 0.0  # its 12.5 px disc lies wholly over the nearer surface
    assert 0.2 < edge < 0.8  # 3 px inside that surface's edge: the lens sees part of it
    assert seen == 1.0  # nothing nearer at its centre
    # Hidden, but "over" already holds: in focus; behind a surface across the focus; blurred
    # less than the surface in front of it.
    assert in_focus == 1.0 and across == 1.0 and blurred_less == 1.0
    # 0.5 behind the nearer surface: its disc (2.78 px) is under that surface's blurred fringe,
    # where "over" takes the fringe's coverage already; the weight takes only its share.
    radius = 100.0 * (1 / 4.0 - 1 / 4.5)
    assert close_behind == pytest.approx(1.0 - radius / LENS_VISIBILITY_RAMP_PX)
    # Half the disc uncovered: about half the weight.
    coverage[:, 20:] = 0.0
    assert 0.35 < lens_visibility_pass(splats, view, _front(coverage, depth))[0] < 0.65
    # A front of opacity 0.35 stops that share of the light.
    glass = lens_visibility_pass(splats, view, _front(np.ones((80, 120)), depth, opacity=0.35))
    assert glass[0] == pytest.approx(0.65)


def test_just_behind_the_front_the_lens_decides_alone():
    """A box's bottom face 0.1 behind its top face (depth 1.6 behind 1.5; its CoC, 12.5 px,
    spans 0.02 scene units at eta 1000; the top's merge range 0.05): the layers take it into
    the top's layer, so no "over" hides it and the weight is the lens's alone, though the top
    is blurred more; past the top's edge the lens sees part of it. Within the top's merge
    range it is the top's own surface."""
    view = SimpleNamespace(**{**vars(SYNTHETIC_VIEW), "eta": 1000.0})
    coverage = np.zeros((80, 120))
    coverage[:, :60] = 1.0
    depth = np.where(coverage > 0, 1.5, np.inf)
    splats = SimpleNamespace(center_px=np.array([(30, 40), (59, 40), (30, 40)], float),
                             view_depth=np.array([1.6, 1.6, 1.54]))
    under, at_edge, own = lens_visibility_pass(splats, view, _front(coverage, depth, 0.05))
    assert under == 0.0
    assert 0.2 < at_edge < 0.8
    assert own == 1.0

def test_behind_a_sharp_surface_the_weight_leaves_it_to_over():
    """A backdrop splat 3 px inside the edge of a nearly sharp surface (CoC -2.4 px against its
    -37.5): the lens sees about half of it, but the half it cannot see would land on that
    surface, which "over" hides anyway; the weight keeps nearly all of it."""
    view = SYNTHETIC_VIEW
    coverage = np.ones((80, 120))
    depth = np.full((80, 120), 8.0)
    depth[:, :60] = 2.1
    splat = SimpleNamespace(center_px=np.array([(57.0, 40.0)]), view_depth=np.array([8.0]))
    assert lens_visibility_pass(splat, view, _front(coverage, depth))[0] > 0.9


def test_disc_taps_cover_the_unit_disc_evenly():
    taps = disc_taps(32)
    radius = np.hypot(*taps.T)
    assert radius.max() < 1.0 and np.abs(taps.mean(axis=0)).max() < 0.05
    # Equal areas: as many taps inside radius 1/sqrt(2) as outside.
    assert np.count_nonzero(radius < np.sqrt(0.5)) == 16


def _card_over_wall(aperture: float = 0.3, **render):
    """The card 2 units away in front of its wall, both behind a focus at 1 unit: the wall is
    blurred more (CoC 55 px per unit of aperture against the card's 41)."""
    data = {**CARD_OVER_WALL, "lens": {"aperture_radius": aperture, "focus_distance": 1.0},
            "render": render}
    return make_scene(data)


def test_applies_to_blurred_views_of_surfels_only():
    scene = _card_over_wall()
    assert uses_lens_visibility(scene, blurred=True)
    assert not uses_lens_visibility(scene, blurred=False)
    assert not uses_lens_visibility(apply_overrides(scene, lens_visibility=False), True)
    models = [replace(scene.models[0], opacity=0.5), scene.models[1]]
    assert uses_lens_visibility(replace(scene, models=models), True)


def test_gpu_matches_the_twin(renderer):
    scene = _card_over_wall()
    splat_set = scene_splats(scene)
    view = renderer.views(scene)[0]
    reference = render_view(scene, splat_set, view)
    weight = reference.lens_visibility
    # The wall behind the card loses its weight; the card and the wall beside it keep theirs
    # (74 LOD nodes drawn: 11 below 0.5, 59 at 1).
    assert np.count_nonzero(weight < 0.5) >= 5 and np.count_nonzero(weight == 1.0) >= 30
    layers = renderer.view_layers(scene, view)
    front = renderer.lens_visibility_pass.targets[0]
    coverage = np.clip(read_texture(front.color_weight)[..., 3], 0, 1)
    np.testing.assert_allclose(coverage, reference.pinhole_front.coverage, atol=1e-4)
    sums = read_texture(front.depth_opacity_range)
    weight = np.maximum(sums[..., 3], 1e-30)
    depth = np.where(sums[..., 3] > 0, sums[..., 0] / weight, np.inf)
    np.testing.assert_allclose(depth, reference.pinhole_front.depth, rtol=1e-4)
    merge_range = np.where(sums[..., 3] > 0, sums[..., 2] / weight, 0.0)
    np.testing.assert_allclose(merge_range, reference.pinhole_front.merge_range, rtol=1e-4,
                               atol=1e-7)
    # The weighted layers: colour sums of every layer, and the image.
    for gpu, ref in zip(layers.color_weights, reference.color_weights, strict=True):
        np.testing.assert_allclose(gpu, ref, atol=2e-4)
    np.testing.assert_allclose(layers.image, reference.image, atol=2e-4)
    # ... which the weight changed.
    plain = render_view(apply_overrides(scene, lens_visibility=False), splat_set, view)
    assert np.abs(plain.image - reference.image).max() > 0.05


def test_hidden_light_against_accum(renderer):
    """The wall's light that the card hides: with the weight the blurred card's surround is
    the lens's, without it the wall's light behind the card shows through the card's fringe."""
    scene = _card_over_wall(aperture=0.4)
    truth = accum_truth(renderer, scene, samples=128)
    with_weight = renderer.render(scene)
    assert renderer.stats["max_coc_px"] > 15.0
    without = renderer.render(apply_overrides(scene, lens_visibility=False))
    gained = psnr(with_weight, truth) - psnr(without, truth)
    print(f"card over wall: {psnr(without, truth):.2f} -> {psnr(with_weight, truth):.2f} dB")
    assert gained >= 5.0  # measured 19.31 -> 26.72 dB


def test_setting_from_scene_file_and_override():
    assert _card_over_wall().render.lens_visibility is True
    assert _card_over_wall(lens_visibility=False).render.lens_visibility is False
    with pytest.raises(DofsplatError, match="lens_visibility"):
        _card_over_wall(lens_visibility="yes")


#: A pawn's plinth (a box) on a board, the chessboard's camera and lens at 200x150: the box's
#: bottom face and the board under it lie 0.1 behind its top face, within the top's CoC (4 px).
PLINTH_ON_BOARD = {
    "camera": {"position": [0.75, 0.8, 2.7], "look_at": [0.45, 0.1, 1.25], "fov_y": 40.0,
               "width": 200, "height": 150},
    "lens": {"aperture_radius": 0.09, "focus_distance": 2.7},
    "model": [
        {"shape": "plane", "size": [1.0, 1.0], "spacing": 0.011, "pattern": "checker",
         "pattern_scale": 0.5, "color": [0.78, 0.66, 0.45], "color2": [0.22, 0.11, 0.05],
         "translate": [0.75, 0.0, 1.25]},
        {"shape": "box", "size": [0.28, 0.05, 0.28], "spacing": 0.007,
         "color": [0.85, 0.82, 0.74], "translate": [0.75, 0.025, 1.25]},
    ],
}


def test_a_box_on_a_board_hides_its_bottom(renderer):
    """Without the weight the box's bottom face and the board under it blend into its blurred
    top (a streaked slab with a hard edge, the chessboard's plinths)."""
    scene = make_scene(PLINTH_ON_BOARD)
    truth = accum_truth(renderer, scene, samples=64)
    with_weight = renderer.render(scene)
    without = renderer.render(apply_overrides(scene, lens_visibility=False))
    print(f"plinth on board: {psnr(without, truth):.2f} -> {psnr(with_weight, truth):.2f} dB")
    assert psnr(with_weight, truth) - psnr(without, truth) >= 0.8  # measured 36.83 -> 38.15


def test_a_blurred_pawns_parts_hidden_behind_each_other(renderer, monkeypatch):
    """The chessboard's blurred pawn f2 (plinth, collar and two spheres, each a few px across)
    on its board: its parts hidden just behind each other share a layer, and the lens decides
    how much of each shows from a pinhole front layer of its own LOD cut. Cut down to 4 px
    nodes that front smeared parts as wide as one node (measured 26.8 dB over the pawn, 29.2
    with the 2 px cut of LENS_VISIBILITY_FOOTPRINT_PX)."""
    scene = load_scene(DEFAULT_SCENE_PATH.parent / "chessboard.toml")
    scene = apply_overrides(replace(scene, models=[m for m in scene.models
                                                   if "white pawn f2" in m.name
                                                   or m.name == "board"]),
                            width=160, height=120)
    truth = accum_truth(renderer, scene, samples=64)
    pawn = (slice(68, 120), slice(104, 160))  # rows from the top
    fine = psnr(renderer.render(scene)[pawn], truth[pawn])
    monkeypatch.setattr(dofsplat.pipeline, "LENS_VISIBILITY_FOOTPRINT_PX", 4.0)
    coarse = psnr(renderer.render(scene)[pawn], truth[pawn])
    print(f"blurred pawn: front cut down to 4 px {coarse:.2f} dB, to 2 px {fine:.2f} dB")
    assert fine - coarse >= 1.5
