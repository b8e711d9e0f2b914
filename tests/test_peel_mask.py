"""The peel mask (LayerPasses.visibility): visibility passes after the first draw only where the
mask says the pixel has work. It only spares work whose result is known, so the image with it
equals the image without it (every pass over the whole view, ``use_peel_mask`` off), and the
mask and its tiles equal their NumPy twins."""

import dataclasses

import numpy as np
import pytest
from conftest import CARD_OVER_WALL, make_scene
from test_layers import _card, _scene

from dofsplat.constants import MASK_OPEN, mask_finished_depth
from dofsplat.pipeline import layer_budget, unbounded_last_layer
from dofsplat.reference import rasterize, visibility_pass
from dofsplat.reference.peel_mask import farthest_near_end, mask_tiles, peel_mask
from dofsplat.reference.render import screen_splats
from dofsplat.scene.camera import Lens
from dofsplat.splats import scene_splats

#: With and without the mask the same fragments land in the same layers in the same order, so
#: the images agree to float32 rounding of the resolve (measured 0 on these scenes).
MASKED_IMAGE_TOL = 1e-5


def _layer_scenes():
    blurred_edge = _scene(
        [_card(1.0, -1.0, 0.0, [0.9, 0.3, 0.1], [0.9, 0.8, 0.1], y=(-0.6, 0.6)),
         _card(3.0, -2.0, 2.0, [0.1, 0.4, 0.9], [0.9, 0.9, 0.9], y=(-1.8, 1.8), spacing=0.02,
               scale=0.2)], aperture=0.12, focus=3.0)
    three_cards = _scene(
        [_card(1.0, -0.5, 0.1, [0.9, 0.2, 0.2], [0.9, 0.6, 0.2], y=(-0.3, 0.3)),
         _card(1.6, -0.3, 0.6, [0.2, 0.8, 0.2], [0.1, 0.3, 0.1], y=(-0.5, 0.4)),
         _card(2.4, -1.2, 1.2, [0.2, 0.3, 0.9], [0.8, 0.8, 0.9], y=(-0.9, 0.9),
               spacing=0.015, scale=0.2)], aperture=0.12, focus=1.6)
    see_through = _scene(
        [_card(1.0, -1.0, 0.0, [0.9, 0.3, 0.1], [0.9, 0.8, 0.1], opacity=0.5),
         _card(3.0, -2.0, 2.0, [0.1, 0.4, 0.9], [0.9, 0.9, 0.9], spacing=0.03)],
        aperture=0.0, focus=3.0)
    card_over_wall = make_scene(CARD_OVER_WALL)
    return {"blurred edge": blurred_edge, "three cards": three_cards,
            "see-through pinhole": see_through, "card over wall pinhole": card_over_wall,
            "card over wall blurred": dataclasses.replace(
                card_over_wall, lens=Lens(aperture_radius=0.15, focus_distance=3.0))}


LAYER_SCENES = _layer_scenes()


@pytest.mark.parametrize("name", list(LAYER_SCENES))
def test_mask_leaves_the_image_as_peeling_every_pixel(renderer, name):
    scene = LAYER_SCENES[name]
    masked = renderer.render(scene)
    # The scenes' blurred and transparent views peel layers after the first; opaque pinhole
    # views have one visibility pass, the unbounded second layer, and no mask.
    layers = renderer.stats["layers"]
    renderer.layer_passes.use_peel_mask = False
    try:
        whole = renderer.render(scene)
    finally:
        renderer.layer_passes.use_peel_mask = True
    assert renderer.stats["layers"] == layers
    np.testing.assert_allclose(masked, whole, rtol=0, atol=MASKED_IMAGE_TOL)


@pytest.mark.parametrize("name", ["three cards", "card over wall blurred", "blurred edge"])
def test_mask_matches_reference(renderer, name):
    scene = LAYER_SCENES[name]
    view = renderer.views(scene)[0]
    gpu = renderer.view_layers(scene, view)
    screen = screen_splats(scene_splats(scene), view)
    frags = rasterize(screen, view)
    budget = layer_budget(scene, view.blurred)
    bounded = budget - 1 if unbounded_last_layer(scene) else budget
    # The mask after each visibility pass that another may follow (of a bounded layer but the
    # last).
    mask, previous = None, None
    for i in range(min(bounded - 1, len(gpu.layer_depths))):
        depth = visibility_pass(frags, view, previous, bound_by_discs_only=budget == 1)
        mask = peel_mask(i, depth, farthest_near_end(frags, view, previous, budget == 1), mask)
        previous = depth
    values = {MASK_OPEN, *(mask_finished_depth(i) for i in range(bounded))}
    assert set(np.unique(mask)) <= values
    # Both kinds of pixel occur: the mask spares work, and leaves work where layers overlap.
    finished_early = mask == mask_finished_depth(0)
    assert 0.1 < finished_early.mean() < 1.0
    # The GPU's 24-bit depth holds the values to 6e-8; a pixel whose farthest near end ties
    # with its bound (float32 against float64) may fall on the other side: a few at most.
    differ = np.abs(gpu.peel_mask - mask) > 1e-6
    assert differ.sum() <= 3, np.argwhere(differ)[:10]
    # The tiles of the GPU's own mask, to the 24-bit depth's step (its read-back and the shader's
    # fetch convert it to float each their own way).
    np.testing.assert_allclose(gpu.peel_mask_tiles, mask_tiles(gpu.peel_mask), rtol=0,
                               atol=1e-7)
