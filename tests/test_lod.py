"""Level of detail: hierarchy invariants, the selection rule, seams, images, the cache."""

import dataclasses

import numpy as np
import pytest
from conftest import make_scene, psnr

from dofsplat import lod
from dofsplat.constants import LOD_COLOR_TOLERANCE, LOD_NODE_OVERLAP
from dofsplat.reference.setup import splat_setup
from dofsplat.scene.camera import Lens
from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene
from dofsplat.splats import hierarchy_splats
from dofsplat.surfels.shapes import plane
from dofsplat.view import make_view

RECEDING_FLOOR = {
    "camera": {"position": [0.0, 0.6, 2.0], "look_at": [0.0, 0.0, -2.0], "fov_y": 45.0,
               "width": 96, "height": 72},
    "lens": {"aperture_radius": 0.08, "focus_distance": 1.2},
    "model": [{"shape": "plane", "size": [3.0, 8.0], "spacing": 0.02, "pattern": "checker",
               "color": [0.9, 0.9, 0.9], "color2": [0.3, 0.3, 0.3], "pattern_scale": 0.5,
               "translate": [0.0, 0.0, -2.0]}],
}


@pytest.fixture(scope="module")
def floor_scene():
    return make_scene(RECEDING_FLOOR)


@pytest.fixture(scope="module")
def floor_hierarchy(floor_scene):
    return lod.build_hierarchy(floor_scene.models[0].surfels)


def test_hierarchy_conserves_area_and_coarsens(floor_hierarchy):
    h = floor_hierarchy
    assert h.levels >= 4
    sizes = np.diff(h.level_offsets)
    assert np.all(sizes[1:] < sizes[:-1])
    area_per_level = [h.area[a:b].sum() for a, b in zip(h.level_offsets[:-1], h.level_offsets[1:],
                                                        strict=True)]
    np.testing.assert_allclose(area_per_level, area_per_level[0], rtol=1e-9)
    # Parents live on the next level; the top level has none.
    for level in range(h.levels - 1):
        p = h.parent[h.level_offsets[level]:h.level_offsets[level + 1]]
        assert np.all((p >= h.level_offsets[level + 1]) & (p < h.level_offsets[level + 2]))
    assert np.all(h.parent[h.level_offsets[-2]:] == -1)
    assert np.all(h.lod_variance[: h.level_offsets[1]] == 0)
    assert np.all(h.color_deviation[: h.level_offsets[1]] == 0)  # so contrasted nodes are coarse
    assert np.all(h.lod_variance >= 0) and np.isfinite(h.axis_u).all()
    # A flat floor's nodes stay flat: their normals (u x v) point up.
    n = np.cross(h.axis_u, h.axis_v)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.all(n[:, 1] > 0.99)


def test_selection_rule_and_exact_cover(floor_scene, floor_hierarchy):
    h = floor_hierarchy
    anchor = np.zeros(3)
    frame = make_view(floor_scene, anchor)
    bias = frame.lod_bias
    chosen = lod.select_nodes(h, frame, anchor, bias, cull=False)
    levels = lod.node_levels(h, chosen)
    assert levels.max() >= 2  # the blurred far floor is drawn coarse
    m = frame.view_from_local
    z = -(h.position @ m[2, :3] + m[2, 3])
    coc = frame.coc_per_inverse_depth * np.abs(1 / z - frame.inverse_focus)
    allowed = bias * ((frame.kappa * coc) ** 2 + frame.prefilter_variance) * _color_allowance(
        h, frame)
    footprint2 = np.maximum((h.axis_u ** 2).sum(1), (h.axis_v ** 2).sum(1))
    # The disc kernel (the floor scene's) widens a blurred coarse node to LOD_NODE_OVERLAP
    # times its LOD variance, and the rule counts that.
    assert frame.disc_kernel
    blur_per_lod = np.where(coc > 0, LOD_NODE_OVERLAP, 1.0)
    acceptable = ((frame.eta / z) ** 2 * blur_per_lod * h.lod_variance <= allowed) | (
        (frame.eta / z) ** 2 * footprint2 <= frame.lod_footprint_px ** 2)
    # The rule holds for every selected node ...
    assert np.all(acceptable[chosen])
    # ... no selected node has an acceptable ancestor, and every surfel is covered exactly once.
    is_chosen = np.zeros(len(h), bool)
    is_chosen[chosen] = True
    node = np.arange(h.level_offsets[1])  # walk every surfel up to the root at once
    cover = np.zeros(len(node), int)
    while np.any(node >= 0):
        alive = node >= 0
        cover[alive] += is_chosen[node[alive]]
        node[alive] = h.parent[node[alive]]
    assert np.all(cover == 1)


def _color_allowance(h, frame):
    """The LOD colour allowance of every node of the floor's hierarchy, from its definition:
    the children's colour variance about their area-weighted mean (E[c^2] - E[c]^2), times the
    cosine of the angle between the floor's normal (+y) and the ray to the node."""
    contrast = np.zeros(len(h))
    for level in range(1, h.levels):
        lo, hi = h.level_offsets[level - 1], h.level_offsets[level]
        parent = h.parent[lo:hi] - hi
        groups = h.level_offsets[level + 1] - hi
        area = np.bincount(parent, h.area[lo:hi], groups)
        mean = np.stack([np.bincount(parent, h.area[lo:hi] * h.color[lo:hi, c], groups)
                         for c in range(3)], 1) / area[:, None]
        square = np.bincount(parent, h.area[lo:hi] * (h.color[lo:hi] ** 2).sum(1), groups)
        variance = np.maximum(square / area - (mean ** 2).sum(1), 0.0)
        contrast[hi:hi + groups] = np.sqrt(variance / 3)
    ray = h.position - frame.eye_local
    contrast *= np.abs(ray[:, 1]) / np.linalg.norm(ray, axis=1)
    return LOD_COLOR_TOLERANCE / np.maximum(contrast, LOD_COLOR_TOLERANCE)


def test_colour_edges_are_drawn_finer(floor_scene, floor_hierarchy):
    """Nodes that blur the checker's edges get a smaller LOD allowance: the cut is finer along
    the edges and the same elsewhere; a single-colour floor has no contrast anywhere."""
    h = floor_hierarchy
    anchor = np.zeros(3)
    frame = make_view(floor_scene, anchor)
    colour_blind = dataclasses.replace(h, color_deviation=np.zeros(len(h)))
    aware = lod.select_nodes(h, frame, anchor, frame.lod_bias, cull=False)
    blind = lod.select_nodes(colour_blind, frame, anchor, frame.lod_bias, cull=False)
    assert len(aware) > len(blind)
    # Where the cuts differ, the colour-blind cut's nodes straddle an edge: their level-0
    # surfels have both colours.
    differ = np.setdiff1d(blind, aware)
    assert len(differ) > 0 and np.all(h.color_deviation[differ] > LOD_COLOR_TOLERANCE)
    levels = lod.node_levels(h, differ)
    for level in np.unique(levels):
        ancestor = np.arange(h.level_offsets[1])  # each surfel's ancestor on this level
        for _ in range(level):
            ancestor = h.parent[ancestor]
        for node in differ[levels == level][:10]:
            grey = h.color[: h.level_offsets[1]][ancestor == node, 0]  # 0.9 or 0.3
            assert grey.max() - grey.min() > 0.5  # both colours under the node
    plain = lod.build_hierarchy(dataclasses.replace(
        floor_scene.models[0].surfels,
        color=np.full_like(floor_scene.models[0].surfels.color, 0.5)))
    assert np.all(plain.color_deviation < 1e-9)


def test_residual_dof_variance_is_psd(floor_scene, floor_hierarchy):
    """Gaussian kernel: a node's screen covariance is its un-blurred footprint plus the DOF
    variance less its own LOD blur (never negative, never more than a level-0 surfel at its
    depth gets)."""
    h = floor_hierarchy
    scene = apply_overrides(floor_scene, kernel="gaussian")
    splats = hierarchy_splats(h, np.zeros(3))
    frame = make_view(scene, np.zeros(3))
    screen = splat_setup(splats, frame)
    sharp = splat_setup(splats, make_view(scene, np.zeros(3), with_coc=False))
    vis = screen.visible
    v = screen.screen_covariance[vis]
    det = v[:, 0] * v[:, 2] - v[:, 1] ** 2
    assert np.all(det > 0) and np.all(v[:, 0] >= frame.prefilter_variance - 1e-9)
    added = (v - sharp.screen_covariance[vis])[:, [0, 2]]
    dof = (frame.kappa * screen.coc_radius_px[vis]) ** 2
    coarse = h.lod_variance[vis] > 0
    tol = 1e-6 * (1 + dof)
    assert np.all(added >= -tol[:, None]) and np.all(added <= (dof + tol)[:, None])
    np.testing.assert_allclose(added[~coarse], np.stack([dof, dof], 1)[~coarse], rtol=1e-6,
                               atol=1e-9)
    assert np.any(added[coarse, 0] < 0.9 * dof[coarse])  # the LOD blur was taken off


def _coverage(renderer, scene):
    view = renderer.view_layers(scene, renderer.views(scene)[0])
    return np.flipud(sum(cw[..., 3] for cw in view.color_weights))


#: Views of the receding floor for the cull tests: its own lens, pinhole, a strong blur with
#: each kernel, a lens-sampling view off the lens centre, and cameras turned aside and down
#: (most of the floor beside or below the image).
CULL_VIEWS = (
    ({}, (0.0, 0.0)),
    ({"lens": {"aperture_radius": 0.0}}, (0.0, 0.0)),
    ({"lens": {"aperture_radius": 0.4, "focus_distance": 1.2}}, (0.0, 0.0)),
    ({"lens": {"aperture_radius": 0.4, "focus_distance": 1.2},
      "render": {"kernel": "gaussian"}}, (0.0, 0.0)),
    ({}, (0.05, -0.06)),
    ({"camera": {"look_at": [2.5, 0.2, -1.0]}}, (0.0, 0.0)),
    ({"camera": {"look_at": [0.0, -2.0, 1.5]}, "lens": {"aperture_radius": 0.3}}, (0.0, 0.0)),
)


@pytest.mark.parametrize(("change", "lens_offset"), CULL_VIEWS)
def test_culled_nodes_are_ones_the_setup_stage_drops(floor_scene, floor_hierarchy, change,
                                                     lens_offset):
    """The cull is conservative: every node of every level whose bound it finds outside the
    view is one the setup stage (NumPy twin) drops too, and so is every node below it (a
    parent's bound holds its children's); the culled cut is the cut less nodes the setup
    stage drops. Where the camera looks aside it drops most of what is unseen."""
    h = floor_hierarchy
    data = {k: dict(v, **change.get(k, {})) for k, v in RECEDING_FLOOR.items() if k != "model"}
    scene = make_scene(data | {"model": RECEDING_FLOOR["model"]})
    anchor = np.zeros(3)
    view = make_view(scene, anchor, lens_offset)
    outside = lod._outside_view(h, view, anchor, 0)
    visible = splat_setup(hierarchy_splats(h, anchor), view).visible
    assert not np.any(visible & outside)
    has_parent = h.parent >= 0
    assert not np.any(outside[h.parent[has_parent]] & ~outside[has_parent])
    bias = view.lod_bias or 0.25  # a lens-sample view draws level 0; cut it as the centre's
    full = lod.select_nodes(h, view, anchor, bias, cull=False)
    culled = lod.select_nodes(h, view, anchor, bias)
    dropped = np.setdiff1d(full, culled)
    assert np.all(np.isin(culled, full)) and not visible[dropped].any()
    if "camera" in change:
        assert len(dropped) > 0.5 * (~visible[full]).sum()


def test_culling_leaves_the_image_unchanged(renderer, monkeypatch):
    """The default scene from a camera turned aside, blurred: the same image, bit for bit, with
    and without the cull, from far fewer splats."""
    import functools

    import dofsplat.pipeline

    scene = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=96, height=72)
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera,
                                                                  look_at=(2.5, 0.3, 0.0)))
    culled = renderer.render(scene)
    drawn = renderer.stats["splats"]
    monkeypatch.setattr(dofsplat.pipeline, "select_nodes",
                        functools.partial(lod.select_nodes, cull=False))
    every = renderer.render(scene)
    assert renderer.stats["splats"] > 1.5 * drawn
    np.testing.assert_array_equal(culled, every)


def test_coverage_is_level_independent_across_seams(renderer, floor_scene):
    """Sum rho over the layers stays ~1 inside the floor with and without LOD, also where the
    selected level changes (no seams: node areas add up)."""
    with_lod = _coverage(renderer, floor_scene)
    without = _coverage(renderer, apply_overrides(floor_scene, lod=False))
    inside = slice(40, 70), slice(12, 84)  # well inside the floor, below its blurred far edge
    for cov in (with_lod, without):
        assert np.abs(cov[inside] - 1).max() < 0.12
    assert np.abs(with_lod[inside] - without[inside]).mean() < 0.02


def test_lod_image_matches_level_0(renderer):
    scene = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=200, height=150)
    with_lod = renderer.render(scene)
    per_level = renderer.stats["splats_per_level"]
    without = renderer.render(apply_overrides(scene, lod=False))
    db = psnr(with_lod, without)
    print(f"default scene 200x150: LOD vs level 0 {db:.2f} dB, splats per level {per_level}")
    assert sum(per_level[1:]) > 0 and db > 36.0


def test_pinhole_uses_level_0_where_nothing_is_blurred(renderer, floor_scene):
    pinhole = dataclasses.replace(floor_scene, lens=Lens())
    renderer.render(apply_overrides(pinhole, lod_bias=0.0, lod_footprint_px=0.0))
    per_level = renderer.stats["splats_per_level"]
    assert per_level[0] > 0 and not any(per_level[1:])


def test_sharp_view_coarsens_where_nodes_are_below_a_pixel(renderer, floor_scene):
    """A pinhole view of the receding floor, whose far surfels are far below a pixel: nodes with
    a footprint under lod_footprint_px are drawn in their children's place, with fewer splats
    and an image as close to the 4x4 supersampled one as level 0's (within 0.5 dB)."""
    pinhole = apply_overrides(dataclasses.replace(floor_scene, lens=Lens()), width=64, height=48)
    sharp = renderer.render(pinhole)
    drawn = renderer.stats["splats_per_level"]
    level0 = renderer.render(apply_overrides(pinhole, lod_footprint_px=0.0))
    drawn0 = renderer.stats["splats_per_level"]
    fine = renderer.render(apply_overrides(pinhole, width=256, height=192, lod=False))
    truth = fine.reshape(48, 4, 64, 4, 4).mean(axis=(1, 3))
    print(f"splats {sum(drawn)} (per level {drawn}) vs level 0 {sum(drawn0)}; "
          f"vs supersampled {psnr(sharp, truth):.2f} / {psnr(level0, truth):.2f} dB")
    assert sum(drawn) < 0.85 * sum(drawn0) and any(drawn[1:])
    assert psnr(sharp, truth) > psnr(level0, truth) - 0.5


def test_cache_reuses_and_invalidates(tmp_path, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_DIR", str(tmp_path))
    surfels = plane(size=(1.0, 1.0), spacing=0.02)
    first = lod.load_or_build(surfels)
    assert list((tmp_path / "lod").glob("*.npz"))
    monkeypatch.setattr(lod, "build_hierarchy", lambda s: pytest.fail("rebuilt"))
    again = lod.load_or_build(surfels)
    np.testing.assert_array_equal(again.area, first.area)
    changed = plane(size=(1.0, 1.0), spacing=0.02)
    changed.color[0] = 0.5
    with pytest.raises(pytest.fail.Exception):
        lod.load_or_build(changed)  # different content: a different key, so a rebuild


def test_cull_bound_holds_the_widened_nodes():
    """The cull bounds a subtree by CULL_BOUND_FACTOR times its largest sigma; the disc kernel
    widens a coarse node's sigma up to sqrt(LOD_NODE_OVERLAP) times its own, which that factor
    must hold (else the cull would drop nodes that reach the image)."""
    assert lod.CULL_BOUND_FACTOR ** 2 >= LOD_NODE_OVERLAP
