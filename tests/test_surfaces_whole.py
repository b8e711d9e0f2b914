"""Surfaces that stay whole under strong blur (docs/design-notes.md: the lens-shear weight and
the layers of one surface as disjoint areas), each against the lens-sampling ground truth.

Thresholds sit a couple of dB under the measured figures (printed with pytest -s) and far above
what the previous resolve gave on the same scene (noted beside each).
"""

import dataclasses

import numpy as np
import pytest
from conftest import make_scene, psnr
from scipy.ndimage import binary_erosion
from truth import accum_truth

from dofsplat.bench.common import aperture_for_coc
from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene


@pytest.fixture(scope="module")
def blurred_floor():
    """The default scene's floor alone (unlit), 160x120, largest CoC 32 px."""
    scene = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=160, height=120,
                            shading="unlit")
    aperture = aperture_for_coc(scene, 32.0)
    floor = dataclasses.replace(scene, models=[m for m in scene.models if m.name == "floor"])
    return apply_overrides(floor, aperture_radius=aperture)


def test_receding_floor_covers_each_pixel_once(renderer, blurred_floor):
    # Without the lens-shear weight the blurred splats of the receding floor summed to 1.32 in
    # its lower rows (its CoC grows by ~1 px per px there); each lens view covers a pixel once.
    layers = renderer.view_layers(blurred_floor, renderer.views(blurred_floor)[0])
    coverage = sum(d[..., 3] for d in layers.depth_opacity_ranges)
    floor_rows = coverage[4:45, 20:140]  # GL rows from the bottom: the floor below the horizon
    print(f"coverage of the blurred floor: {floor_rows.min():.3f} .. {floor_rows.max():.3f}")
    assert floor_rows.min() >= 0.88 and floor_rows.max() <= 1.10  # measured 0.95 .. 1.08


def test_receding_floor_against_accum(renderer, blurred_floor):
    truth = accum_truth(renderer, blurred_floor, samples=128)
    fast = renderer.render(blurred_floor)
    db = psnr(fast, truth)
    print(f"blurred floor: splat vs accum(128) {db:.2f} dB")  # 41 dB; 28 before the weight
    assert db >= 36.0


def test_sharp_card_hides_a_blurred_wall(renderer):
    """An opaque in-focus card 0.3 units in front of a strongly blurred checker wall: inside the
    card nothing of the wall shows through, and the card's edge over the wall is the lens's."""
    scene = make_scene({
        "camera": {"position": [0, 0, 0], "look_at": [0, 0, -1], "fov_y": 40,
                   "width": 120, "height": 90},
        "lens": {"aperture_radius": 0.3, "focus_distance": 1.0},
        "model": [
            {"shape": "plane", "size": [0.4, 0.4], "spacing": 0.004, "color": [0.9, 0.3, 0.1],
             "rotate_deg": [90, 0, 0], "translate": [0, 0, -1.0]},
            {"shape": "plane", "size": [4, 4], "spacing": 0.02, "pattern": "checker",
             "pattern_scale": 0.2, "color": [0.9, 0.9, 0.9], "color2": [0.1, 0.2, 0.6],
             "rotate_deg": [90, 0, 0], "translate": [0, 0, -1.3]},
        ],
    })
    truth = accum_truth(renderer, scene, samples=128)
    fast = renderer.render(scene)
    assert renderer.stats["max_coc_px"] > 5.0
    h, w = fast.shape[:2]
    inside = np.zeros((h, w), bool)
    inside[h // 2 - 12 : h // 2 + 12, w // 2 - 12 : w // 2 + 12]  = True  # the card's middle
    # the card's own coverage ripple (jittered samples, a few %; measured 0.013 off its colour)
    # is all that lets the wall through, in accum's pinhole views as much as here
    assert np.abs(fast[inside, :3] - [0.9, 0.3, 0.1]).max() <= 0.03
    # Measured: up to 0.008 more of the wall than accum shows, at 5 % of the card's middle pixels
    # (where its coverage dips below 1; issue 12's closing note).
    assert np.abs(fast[inside, :3] - truth[inside, :3]).max() <= 0.012
    db = psnr(fast, truth)
    print(f"sharp card over blurred wall: splat vs accum(128) {db:.2f} dB")
    assert db >= 34.0


def test_hidden_table_stays_hidden_under_an_opaque_board(renderer):
    """The chessboard's board and the table 0.06 below it, unlit, pinhole: inside the board the
    frame equals the board's frame alone (no point of the lens sees the table there). A fragment
    on its splat's tangent plane has the surface's own depth and a range of one disc radius, so
    the table's coarse splats (0.04 apart) no longer join the board's layer at this grazing angle
    (splat_fragment.glsl's fragment_depth_interval()); while their range was widened by the
    viewing angle for every fragment, the resolve averaged the table into the board (0.31)."""
    def scene(with_table: bool):
        models = [{"shape": "plane", "size": [3.0, 3.0], "spacing": 0.02, "pattern": "checker",
                   "pattern_scale": 0.375, "color": [0.78, 0.66, 0.45],
                   "color2": [0.22, 0.11, 0.05]}]
        if with_table:
            models.append({"shape": "plane", "size": [5.0, 5.0], "spacing": 0.04,
                           "color": [0.16, 0.1, 0.07], "translate": [0.0, -0.06, 0.0]})
        return make_scene({
            "camera": {"position": [0, 0.8, 2.4], "look_at": [0, 0, 0], "fov_y": 40,
                       "width": 80, "height": 60},
            "render": {"shading": "unlit"}, "model": models})

    board_alone = renderer.render(scene(False))
    on_table = renderer.render(scene(True))
    covered = board_alone[..., 3] > 0.9
    # the board's interior: 2 px in from where its own frame's coverage falls off
    interior = binary_erosion(covered, iterations=2)
    assert interior.sum() > 1000
    diff = np.quantile(np.abs(on_table[interior, :3] - board_alone[interior, :3]).max(axis=1), 0.9)
    print(f"hidden table through the board: 90 % of the interior within {diff:.3f}")
    # Measured 0.002 (before the tangent-plane range: 0.31, the light squares pulled halfway to
    # the table's colour).
    assert diff <= 0.02


def extra_row_step(image: np.ndarray, truth: np.ndarray) -> float:
    """The largest row-to-row step of ``image`` beyond the truth's own: a line the layers
    draw across a blurred surface, which the lens's image lacks."""
    return float(np.abs(np.diff(image[..., :3], axis=0) - np.diff(truth[..., :3], axis=0)).max())


def test_blurred_sphere_meets_the_floor_without_a_line(renderer):
    """The default scene at 160x120 with a 16 px CoC (the trade benchmark's strong case): under
    the blurred red sphere its fringe and the floor in front of it share a surface of layers.
    While the resolve merged their sums only where their coverages added up to at most 1.25
    (and composited "over" above that), the switch drew a stair-stepped line across the
    fringe's lower edge; the coverages as disjoint areas change the share smoothly
    (resolve.frag)."""
    scene = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=160, height=120)
    scene = apply_overrides(scene, aperture_radius=aperture_for_coc(scene, 16.0))
    truth = accum_truth(renderer, scene, samples=128)
    fast = renderer.render(scene)
    region = (slice(85, 115), slice(5, 60))  # under the sphere, rows from the top
    db = psnr(fast[region], truth[region])
    step = extra_row_step(fast[region], truth[region])
    print(f"under the blurred sphere: {db:.2f} dB, largest extra step {step:.3f}")
    # Measured against accum 512: 33.7 dB and 0.063 (the threshold rule: 31.2 dB and 0.111).
    assert db >= 32.5
    assert step <= 0.085
    # Where the blurred blue sphere's fringe meets the floor's far edge behind it, the floor's
    # layer failed the same-surface test on one row and passed it on the next: a stair-stepped
    # edge, extra row step 0.079 against this accum 128, now 0.031 with the switch to "over"
    # faded (LAYER_MERGE_FADE).
    fringe = (slice(44, 60), slice(36, 56))
    fringe_step = extra_row_step(fast[fringe], truth[fringe])
    print(f"blue sphere's fringe over the floor's far edge: largest extra step {fringe_step:.3f}")
    assert fringe_step <= 0.045


@pytest.mark.parametrize("models", [None, ["floor"], ["near sphere"]])
def test_forced_layers_leave_one_surface_whole(renderer, models):
    """A pinhole frame peeled into 4 bounded layers (``--layers 4``) equals the default frame
    (two, the second unbounded): the layers of one surface add up to it whatever their count,
    on the default scene, its receding floor alone and a sphere alone (measured 47.7 dB, 97 dB
    and identical)."""
    scene = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=200, height=150,
                            aperture_radius=0.0)
    if models is not None:
        scene = dataclasses.replace(scene, models=[m for m in scene.models if m.name in models])
    default = renderer.render(scene)
    forced = renderer.render(apply_overrides(scene, layers=4))
    db = psnr(forced, default)
    print(f"{models or 'default scene'}: --layers 4 against the default pinhole frame {db:.2f} dB")
    assert db >= 45.0


def test_blurred_floor_and_wall_meet_without_a_line(renderer):
    """A checker floor meeting a wall at a right angle, both far behind the focus and strongly
    blurred: across the junction the lens blends the two, and the layers show no line there,
    at level 0 nor with LOD (the default). With LOD the wall stays opaque: its coarse nodes
    overlap enough to tile (LOD_NODE_OVERLAP; before, their coverage rippled and the black
    background showed through in a grid of dots, alpha down to 0.958). And the wall's layer
    joins the floor's surface on every row: the resolve tests a layer against its surface's link
    layer (LAYER_LINK_COVERAGE); against the surface's mean it joined on one row and not the
    next, a line a few rows below the junction, 0.074 of extra step."""
    scene = make_scene({
        "camera": {"position": [0, 0.6, 2.0], "look_at": [0, 0.3, -1.0], "fov_y": 45,
                   "width": 120, "height": 90},
        "lens": {"aperture_radius": 0.08, "focus_distance": 0.8},
        "model": [
            {"shape": "plane", "size": [4, 4], "spacing": 0.02, "pattern": "checker",
             "pattern_scale": 0.25, "color": [0.9, 0.85, 0.7], "color2": [0.2, 0.3, 0.5],
             "translate": [0, 0, -1.0]},
            {"shape": "plane", "size": [4, 2], "spacing": 0.02, "color": [0.7, 0.3, 0.2],
             "rotate_deg": [90, 0, 0], "translate": [0, 1.0, -3.0]},
        ],
    })
    truth = accum_truth(renderer, scene, samples=128)
    wall = (slice(12, 32), slice(30, 90))  # rows from the top

    def measure(image: np.ndarray) -> tuple[float, float, float]:
        return psnr(image, truth), extra_row_step(image, truth), float(image[wall][..., 3].min())

    lod = measure(renderer.render(scene))
    assert renderer.stats["max_coc_px"] > 8.0
    level0 = measure(renderer.render(apply_overrides(scene, lod=False)))
    for name, (db, step, alpha) in (("LOD", lod), ("level 0", level0)):
        print(f"blurred floor meeting a wall, {name}: {db:.2f} dB, largest extra row step "
              f"{step:.3f}, wall alpha from {alpha:.3f}")
    assert level0[0] >= 48.0 and lod[0] >= 46.0  # measured 51.9 and 48.9 (46.6 with the mean)
    assert level0[1] <= 0.03 and lod[1] <= 0.03  # no line (measured 0.018 and 0.021)
    assert level0[2] >= 0.99 and lod[2] >= 0.99  # the wall opaque (measured 0.9999 and 0.998)
