"""Surface layers: partial occlusion, no intensity leakage, transparency, overlapping depths.

Each case is a purpose-built scene measured against accum (N = 128) in the band where the claim
lives; the PSNRs of splat, postfilter and a 16-sample accum are printed (pytest -s) and the
thresholds sit a few dB under the measured splat figures. The postfilter baseline must be
clearly worse where it is known to fail (partial occlusion).
"""

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import make_scene, psnr
from truth import accum_truth

from dofsplat.constants import (
    LAYER_MERGE_FADE,
    LAYER_MERGE_RANGES,
    OPAQUE_BLURRED_LAYERS,
    PINHOLE_LAYERS,
)
from dofsplat.reference import resolve_pass

W, H = 120, 90


def _card(z, x0, x1, color, color2, opacity=1.0, y=(-1.0, 1.0), spacing=0.01, scale=0.1):
    """An axis-aligned card facing the camera, spanning [x0, x1] x y at depth z (camera at 0)."""
    return {"shape": "plane", "size": [x1 - x0, y[1] - y[0]], "spacing": spacing,
            "pattern": "checker", "color": color, "color2": color2, "pattern_scale": scale,
            "rotate_deg": [90.0, 0.0, 0.0], "opacity": opacity,
            "translate": [(x0 + x1) / 2, (y[0] + y[1]) / 2, -z]}


def _scene(models, aperture, focus):
    return make_scene({
        "camera": {"position": [0, 0, 0], "look_at": [0, 0, -1], "fov_y": 40.0,
                   "width": W, "height": H},
        "lens": {"aperture_radius": aperture, "focus_distance": focus},
        "model": models,
    })


def _renders(renderer, scene):
    truth = accum_truth(renderer, scene, samples=128)
    out = {m: renderer.render(scene, method=m) for m in ("splat", "postfilter")}
    out["accum16"] = accum_truth(renderer, scene, samples=16)
    return truth, out


def _edge_px(scene, x, z):
    return W / 2 + scene.camera.eta * x / z


def _report(name, truth, out, mask):
    db = {m: psnr(img, truth, mask) for m, img in out.items()}
    print(f"{name}: " + ", ".join(f"{m} {v:.2f} dB" for m, v in db.items()))
    return db


def test_partial_occlusion_blurred_foreground_edge(renderer):
    """(a) Sharp background, strongly blurred foreground edge: behind the fringe the background
    shows through."""
    models = [_card(1.0, -1.0, 0.0, [0.9, 0.3, 0.1], [0.9, 0.8, 0.1], y=(-0.6, 0.6)),
              _card(3.0, -2.0, 2.0, [0.1, 0.4, 0.9], [0.9, 0.9, 0.9], y=(-1.8, 1.8), spacing=0.02,
                    scale=0.2)]
    scene = _scene(models, aperture=0.12, focus=3.0)
    truth, out = _renders(renderer, scene)
    coc = scene.camera.eta * 0.12 * abs(1 / 1.0 - 1 / 3.0)
    assert coc > 8
    edge = _edge_px(scene, 0.0, 1.0)
    cols = np.abs(np.arange(W) + 0.5 - edge) <= coc
    mask = np.zeros((H, W), bool)
    mask[25:65, cols] = True
    db = _report("(a) partial occlusion band", truth, out, mask)
    assert db["splat"] > 30.0
    assert db["splat"] > db["postfilter"] + 3.0


def test_no_leakage_sharp_foreground_over_blurred_background(renderer):
    """(b) The band just inside a sharp foreground edge keeps its colour: the blurred background
    does not smear over it."""
    models = [_card(1.0, -1.0, 0.0, [0.9, 0.9, 0.9], [0.6, 0.6, 0.6], y=(-0.6, 0.6), scale=0.3),
              _card(4.0, -3.0, 3.0, [0.05, 0.05, 0.6], [0.9, 0.1, 0.1], y=(-2.5, 2.5),
                    spacing=0.025, scale=0.25)]
    scene = _scene(models, aperture=0.12, focus=1.0)
    truth, out = _renders(renderer, scene)
    coc = scene.camera.eta * 0.12 * abs(1 / 4.0 - 1 / 1.0)
    edge = _edge_px(scene, 0.0, 1.0)
    x = np.arange(W) + 0.5
    mask = np.zeros((H, W), bool)
    mask[25:65, (x < edge - 1.5) & (x > edge - coc)] = True
    db = _report("(b) inside the sharp edge", truth, out, mask)
    assert db["splat"] > 33.0


@pytest.mark.parametrize("focus_on", ["transparent card", "wall"])
def test_transparent_surface_in_and_out_of_focus(renderer, focus_on):
    """(c) A 50 % transparent card in front of a textured wall."""
    models = [_card(1.5, -0.6, 0.4, [0.9, 0.2, 0.2], [0.9, 0.9, 0.2], opacity=0.5,
                    y=(-0.4, 0.4)),
              _card(2.5, -2.0, 2.0, [0.1, 0.6, 0.2], [0.9, 0.9, 0.9], y=(-1.5, 1.5),
                    spacing=0.015, scale=0.15)]
    scene = _scene(models, aperture=0.15, focus=1.5 if focus_on == "transparent card" else 2.5)
    truth, out = _renders(renderer, scene)
    mask = np.zeros((H, W), bool)
    mask[10:80, 10:110] = True
    db = _report(f"(c) transparent card, focus on {focus_on}", truth, out, mask)
    assert db["splat"] > 30.0
    # The card really is half transparent: the wall's texture shows through it in the truth.
    card = truth[38:52, 40:60, :3]
    assert card.std() > 0.02


def test_three_surfaces_overlapping_in_depth(renderer):
    """(d) Three cards at three depths overlapping each other, the middle one in focus."""
    models = [_card(1.0, -0.5, 0.1, [0.9, 0.2, 0.2], [0.9, 0.6, 0.2], y=(-0.3, 0.3)),
              _card(1.6, -0.3, 0.6, [0.2, 0.8, 0.2], [0.1, 0.3, 0.1], y=(-0.5, 0.4)),
              _card(2.4, -1.2, 1.2, [0.2, 0.3, 0.9], [0.8, 0.8, 0.9], y=(-0.9, 0.9),
                    spacing=0.015, scale=0.2)]
    scene = _scene(models, aperture=0.12, focus=1.6)
    truth, out = _renders(renderer, scene)
    renderer.render(scene)  # the fast frame: where the cards overlap, each needs a layer
    assert renderer.stats["layers"] >= 3
    mask = np.zeros((H, W), bool)
    mask[15:75, 15:105] = True
    db = _report("(d) three overlapping surfaces", truth, out, mask)
    assert db["splat"] > 30.0


def test_layers_only_as_needed(renderer):
    """PINHOLE_LAYERS for an opaque pinhole frame (a silhouette's fringe over what lies behind
    it); up to OPAQUE_BLURRED_LAYERS under blur and DEFAULT_LAYER_CAP with transparency;
    --layers caps."""
    opaque = [_card(1.0, -1.0, 0.0, [0.9, 0.3, 0.1], [0.9, 0.8, 0.1]),
              _card(3.0, -2.0, 2.0, [0.1, 0.4, 0.9], [0.9, 0.9, 0.9], spacing=0.03)]
    renderer.render(_scene(opaque, aperture=0.0, focus=3.0))
    assert renderer.stats["layers"] == PINHOLE_LAYERS
    renderer.render(_scene(opaque, aperture=0.06, focus=3.0))
    assert 2 <= renderer.stats["layers"] <= OPAQUE_BLURRED_LAYERS
    see_through = [dict(opaque[0], opacity=0.5), opaque[1]]
    renderer.render(_scene(see_through, aperture=0.0, focus=3.0))
    assert renderer.stats["layers"] >= 2
    from dofsplat.scene.config import apply_overrides
    renderer.render(apply_overrides(_scene(opaque, aperture=0.06, focus=3.0), layers=1))
    assert renderer.stats["layers"] == 1


def _pixel_layer(coverage: float, color: np.ndarray, depth: float,
                 merge_range: float) -> tuple[np.ndarray, np.ndarray]:
    """One layer's (sum rho c, sum rho) and (sum rho z, sum rho opacity, sum rho merge range,
    sum rho) sums at a single opaque pixel."""
    cw = np.array([[[*(coverage * color), coverage]]])
    dor = np.array([[[coverage * depth, coverage, coverage * merge_range, coverage]]])
    return cw, dor


def _resolve_pixel(*layers: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """resolve_pass of ``_pixel_layer`` layers, front to back, over black: the pixel's RGBA."""
    return resolve_pass([c for c, _ in layers], [d for _, d in layers],
                        SimpleNamespace(width=1, height=1), np.zeros(3), False)[0, 0]


def test_resolve_takes_one_surfaces_coverages_as_disjoint_areas():
    """The resolve's grouping (twin of resolve.frag; test_twin holds the GPU to it): inside one
    surface a layer adds min(its coverage, the area left free), so the share of the layer behind
    changes smoothly with the coverages, where the former rule (merge the sums up to a summed
    coverage of 1.25, else "over") jumped; layers far apart in depth composite "over"."""
    red, green = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])

    def resolve(front: float, back: float, back_depth: float = 1.0) -> np.ndarray:
        return _resolve_pixel(_pixel_layer(front, red, 1.0, 0.1),
                              _pixel_layer(back, green, back_depth, 0.1))

    np.testing.assert_allclose(resolve(0.6, 0.4), [0.6, 0.4, 0, 1])  # pieces of one surface
    np.testing.assert_allclose(resolve(1.0, 1.0), [1.0, 0, 0, 1])  # the front covers: occlusion
    np.testing.assert_allclose(resolve(0.7, 0.6), [0.7, 0.3, 0, 1])  # the rest of the pixel
    # a surface 2 units behind (beyond half the summed ranges): "over"
    np.testing.assert_allclose(resolve(0.5, 0.5, back_depth=3.0), [0.5, 0.25, 0, 0.75])
    # the back layer's share, as the summed coverage passes the former threshold of 1.25
    shares = [resolve(0.8, back)[1] for back in np.linspace(0.3, 0.6, 31)]
    assert np.abs(np.diff(shares)).max() <= 0.011


def test_resolve_chains_the_layers_of_one_surface():
    """A layer joins the open surface by its depth against that surface's link layer (the last
    that joined with LAYER_LINK_COVERAGE of the link's coverage or more), not the surface's
    mean: a blurred floor in two layers (near one with a small range, far one with a wide one)
    and the wall it meets just behind the far one are one surface, their coverages disjoint
    areas that fill the pixel. The mean of the floor's layers lies too far in front for the wall
    (its gap 1.67 against 1.58 half-ranges summed), which made it composite "over" on some rows
    and join on others: a line across the blurred junction (tests/test_surfaces_whole). A layer
    far behind the link still starts a surface of its own, and a faint layer between two
    surfaces does not link them."""
    floor, wall = np.array([0.6, 0.5, 0.4]), np.array([0.7, 0.3, 0.2])
    layer, resolve = _pixel_layer, _resolve_pixel
    near_floor, far_floor = layer(0.37, floor, 3.01, 1.80), layer(0.53, floor, 3.64, 3.19)
    np.testing.assert_allclose(resolve(near_floor, far_floor, layer(0.10, wall, 5.05, 0.53)),
                               [*(0.9 * floor + 0.1 * wall), 1.0])
    # 3 units behind the far floor layer, beyond half their summed ranges (1.86): "over"
    np.testing.assert_allclose(resolve(near_floor, far_floor, layer(0.10, wall, 6.7, 0.53)),
                               [*(0.9 * floor + 0.1 * 0.1 * wall), 1 - 0.1 * 0.9])
    # igea's case: a face (0.5), a stray fringe within its range (0.02, far less than 0.25 of
    # the face's coverage), and behind both a surface within the fringe's range, not the face's
    face, behind = np.array([0.29, 0.27, 0.25]), np.array([0.2, 0.19, 0.17])
    out = resolve(layer(0.5, face, 0.131, 0.022), layer(0.02, face, 0.147, 0.022),
                  layer(0.4, behind, 0.157, 0.010))
    np.testing.assert_allclose(out, [*(0.52 * face + 0.48 * 0.4 * behind), 1 - 0.48 * 0.6])
    # the same middle layer with a quarter of the face's coverage links them
    out = resolve(layer(0.5, face, 0.131, 0.022), layer(0.125, face, 0.147, 0.022),
                  layer(0.4, behind, 0.157, 0.010))
    np.testing.assert_allclose(out, [*(0.625 * face + 0.375 * behind), 1.0])


def test_resolve_fades_the_switch_to_over_behind_a_less_blurred_surface():
    """A layer that fails the same-surface test by a little and is much more blurred than its
    link (a blurred floor's far edge behind a sphere's fringe) starts its surface with the free
    area a joining layer would take, fading to "over" over LAYER_MERGE_FADE limits, so that its
    share changes smoothly where its gap crosses the limit; behind a surface of its own blur the
    switch stays at the limit (scans' fringes over what lies behind them want "over")."""
    red, green = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])

    def green_share(gap: float, back_range: float) -> float:
        return _resolve_pixel(_pixel_layer(0.6, red, 1.0, 0.1),
                              _pixel_layer(0.5, green, 1.0 + gap, back_range))[1]

    blurred_limit = LAYER_MERGE_RANGES * (0.1 + 1.0)  # the back's range 10x the front's
    assert green_share(blurred_limit * 0.999, 1.0) == pytest.approx(0.4)  # joins: the free area
    assert green_share(blurred_limit * 1.001, 1.0) == pytest.approx(0.4, abs=1e-4)
    assert green_share(blurred_limit * (1.0 + LAYER_MERGE_FADE) * 1.001, 1.0) == pytest.approx(
        0.4 * 0.5)  # "over"
    shares = [green_share(g, 1.0) for g in np.linspace(0.9, 1.6, 71) * blurred_limit]
    assert np.abs(np.diff(shares)).max() <= 0.02
    assert np.all(np.diff(shares) <= 1e-12)  # a farther gap never shows more of it
    sharp_limit = LAYER_MERGE_RANGES * (0.1 + 0.1)  # the same blur: the switch at the limit
    assert green_share(sharp_limit * 1.001, 0.1) == pytest.approx(0.4 * 0.5)
