"""The NumPy thin-lens ray tracer (dofsplat.bench.raytrace), the analytic ground truth of the
procedural scenes: it agrees with the splat renderer where splatting has no error to make (the
flat interior of a surface, pinhole), its blur is the lens's disc, and what it cannot trace it
refuses in one line."""

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import CARD_OVER_WALL
from numpy.lib.stride_tricks import sliding_window_view

from dofsplat.bench.raytrace import raytrace
from dofsplat.errors import DofsplatError
from dofsplat.scene import Model, Scene
from dofsplat.scene.camera import Camera
from dofsplat.scene.config import scene_from_dict
from dofsplat.surfels import shapes


def _flat(image: np.ndarray, k: int) -> np.ndarray:
    """Pixels whose k x k neighbourhood has one value in every channel (edge pixels padded)."""
    p = k // 2
    padded = np.pad(image, ((p, p), (p, p), (0, 0)), mode="edge")
    win = sliding_window_view(padded, (k, k), axis=(0, 1))
    return (win.max(axis=(-1, -2)) - win.min(axis=(-1, -2))).max(axis=2) == 0


def test_pinhole_unlit_interior_matches_the_renderer(renderer):
    """Pinhole, unlit, two checkered planes: where the traced image is constant over 5 x 5
    pixels (the renderer's reconstruction blurs checker edges and silhouettes by about 2 px, so
    3 x 3 is not enough), the tracer has coverage exactly 1, the renderer at least 0.96 (its
    partition of unity dips about 3.5 % between surfels: a renderer property, measured here
    0.965-1.0), and the colours agree within 0.02 once the renderer's colour is divided by its
    coverage (the background is black; measured 0.011)."""
    scene = scene_from_dict(CARD_OVER_WALL, Path("."), "card over wall")
    traced = raytrace(scene)
    splat = renderer.render(scene)
    assert traced.shape == splat.shape == (60, 80, 4) and traced.dtype == np.float32
    inside = _flat(traced, 5) & (traced[..., 3] == 1.0)
    assert inside.sum() > 100
    assert np.all(splat[..., 3][inside] > 0.96)
    colour = np.divide(splat[..., :3], splat[..., 3:], out=np.zeros_like(splat[..., :3]),
                       where=splat[..., 3:] > 0)
    assert np.abs(traced[..., :3] - colour)[inside].max() < 0.02
    # Both checkers' colours show up (the pattern and the plane order are the same).
    assert {tuple(round(float(x), 3) for x in c) for c in traced[inside][:, :3]} >= {
        (0.9, 0.2, 0.2), (0.2, 0.3, 0.9), (0.9, 0.9, 0.8), (0.2, 0.6, 0.2)}
    # The background is black and empty where no ray hits (the top-left corner's left of the
    # wall's edge at x = -0.95, depth 3: column 13.9).
    assert np.all(traced[:, :13] == 0.0)


def test_pinhole_phong_sphere_interior_matches_the_renderer(renderer):
    """A Phong-shaded sphere under a directional light, with a highlight: interior pixels (all
    rays of the 5 x 5 neighbourhood hit) agree within 0.02, mean below 0.004. The renderer
    shades per surfel and blends the surfels' colours over its ~1 px footprint, the tracer
    shades every ray at its own hit, so they differ by the shading's change over a footprint:
    measured max 0.0074 without specular, 0.012-0.013 with (spacing 0.02 and 0.01), mean 0.002;
    the renderer's coverage there is >= 0.98."""
    data = {
        "camera": {"position": [0, 0, 3], "look_at": [0, 0, 0], "width": 80, "height": 60},
        "render": {"shading": "phong", "ambient": 0.2},
        "light": [{"direction": [-0.5, -0.7, -1.0], "intensity": 0.9}],
        "model": [{"shape": "sphere", "radius": 0.8, "spacing": 0.02, "color": [0.7, 0.4, 0.2],
                   "specular": 0.4, "shininess": 20.0}],
    }
    scene = scene_from_dict(data, Path("."), "phong sphere")
    traced = raytrace(scene)
    splat = renderer.render(scene)
    inside = _flat(traced[..., 3:], 5) & (traced[..., 3] == 1.0)
    assert inside.sum() > 1000
    diff = np.abs(traced[..., :3] - splat[..., :3])[inside].max(axis=1)
    assert diff.max() < 0.02 and diff.mean() < 0.004
    # The highlight is there: the brightest traced pixel exceeds the diffuse maximum.
    diffuse_max = (0.2 + 0.9) * 0.7
    assert traced[..., 0].max() > diffuse_max + 0.1


def _edge_scene(width: int, height: int) -> tuple[dict, float]:
    """A large plane facing the camera at depth 2 covering the right half of the view, the
    lens focused at depth 1: the CoC radius R = eta a |1/2 - 1/1| = 8 px."""
    eta = height / (2.0 * math.tan(math.radians(40.0) / 2.0))
    coc = 8.0
    aperture = coc / (eta * 0.5)
    data = {
        "camera": {"position": [0, 0, 0], "look_at": [0, 0, -1], "width": width,
                   "height": height},
        "lens": {"aperture_radius": aperture, "focus_distance": 1.0},
        "model": [{"shape": "plane", "size": [4.0, 4.0], "spacing": 0.05,
                   "rotate_deg": [90.0, 0.0, 0.0], "translate": [2.0, 0.0, -2.0],
                   "color": [1.0, 1.0, 1.0]}],
    }
    return data, coc


def _disc_edge_fraction(u: np.ndarray) -> np.ndarray:
    """Share of a unit disc beyond the line at signed distance u from its centre (the edge
    spread function of a disc blur)."""
    u = np.clip(u, -1.0, 1.0)
    return (np.arccos(u) - u * np.sqrt(1.0 - u * u)) / math.pi


def _crossing(profile: np.ndarray, level: float) -> float:
    """Sub-pixel column (pixel centres at i + 0.5) where a rising profile crosses ``level``."""
    i = int(np.argmax(profile >= level))
    return i - 0.5 + (level - profile[i - 1]) / (profile[i] - profile[i - 1])


def _step_position(profile: np.ndarray) -> float:
    """Column of the 0 -> 1 step with the same area as a rising coverage profile."""
    return len(profile) - float(profile.sum())


def test_blurred_edge_is_the_lens_disc(renderer):
    """The out-of-focus edge of a plane is the disc's edge spread function of radius R: its
    support is 2R wide and its 10-90 % width is 2 * 0.6870 R = 1.374 R (not 2R: a disc's ESF
    rises most of the way in its middle), both within 10 %, and it is centred on the pinhole
    edge (the plane's edge at x = 0, the image centre). R agrees with the renderer's
    max_coc_px (the formula at the plane's depth)."""
    data, coc = _edge_scene(48, 16)
    scene = scene_from_dict(data, Path("."), "edge")
    traced = raytrace(scene, lens_samples=256, pixel_samples=4)
    profile = traced[..., 3].astype(np.float64).mean(axis=0)
    assert profile[0] == 0.0 and profile[-1] == 1.0
    width_10_90 = _crossing(profile, 0.9) - _crossing(profile, 0.1)
    u10 = 0.6870  # _disc_edge_fraction(-u10) = 0.1... by symmetry f(u10) = 0.1
    assert abs(_disc_edge_fraction(np.array(u10)) - 0.1) < 1e-3
    assert abs(width_10_90 - 2 * u10 * coc) < 0.1 * 2 * u10 * coc
    covered = np.flatnonzero((profile > 0.002) & (profile < 0.998))
    support = covered[-1] - covered[0] + 1  # pixels touched, incl. the box filter's +1 px
    assert abs(support - 2 * coc) <= 0.1 * 2 * coc + 1
    assert abs(_crossing(profile, 0.5) - 24.0) < 0.25
    expected = _disc_edge_fraction((24.0 - (np.arange(48) + 0.5)) / coc)
    assert np.abs(profile - expected).max() < 0.06  # the box filter and 256 lens samples
    renderer.render(scene)
    assert renderer.stats["max_coc_px"] == pytest.approx(coc, rel=1e-3)


@pytest.mark.parametrize("spacing", [0.08, 0.12, 0.16])
@pytest.mark.parametrize("edge_px", [24.0, 24.3])
def test_pinhole_edge_crosses_one_half_on_the_true_edge(renderer, spacing, edge_px):
    """Issue 12: in the default (two-layer) pinhole frame a plane's border is partial coverage
    whose 1/2 crossing lies on the true edge within 0.2 px, at surfel spacings of 0.9-1.8 px.
    The renderer's crossing is interpolated linearly between pixel centres (its profile is
    smooth over about 2 px); the truth, a box-filtered step, which that interpolation would
    misplace, is checked by where a step of its area lies. Measured 0.01-0.13 px; before the
    border's area weights came from the grid continued past it (surfels.shapes._ghost_ring)
    the crossing was 0.24-0.4 px outside."""
    data, _ = _edge_scene(48, 16)
    eta = 16 / (2.0 * math.tan(math.radians(40.0) / 2.0))
    shift = (edge_px - 24.0) / eta * 2.0  # scene units at depth 2
    model = {**data["model"][0], "spacing": spacing, "translate": [2.0 + shift, 0.0, -2.0]}
    scene = scene_from_dict({**data, "lens": {"aperture_radius": 0.0}, "model": [model]},
                            Path("."), "pinhole edge")
    truth = raytrace(scene, lens_samples=1, pixel_samples=64)[..., 3].mean(axis=0)
    assert abs(_step_position(truth) - edge_px) < 0.02
    splat = renderer.render(scene)[..., 3].astype(np.float64).mean(axis=0)
    print(f"spacing {spacing}: 1/2 at {_crossing(splat, 0.5):.3f} px, true {edge_px}")
    assert abs(_crossing(splat, 0.5) - edge_px) < 0.2


def test_refuses_what_it_cannot_trace():
    """A model that is not a procedural shape, and a translucent one, raise one line naming
    the model and why."""
    surfels = shapes.plane()
    scene = Scene(camera=Camera(width=8, height=6), models=[Model("loose", surfels)])
    with pytest.raises(DofsplatError, match=r"model 'loose' is surfels .* not a procedural"):
        raytrace(scene)
    data = {"camera": {"width": 8, "height": 6},
            "model": [{"shape": "box", "name": "glass", "opacity": 0.5}]}
    with pytest.raises(DofsplatError, match=r"model 'glass' has opacity 0.5 < 1") as err:
        raytrace(scene_from_dict(data, Path("."), "glass"))
    assert "\n" not in str(err.value)


def test_lens_shear_focuses_at_the_focus_distance():
    """The rays of a pixel meet at view depth P (make_view's shear, lens_shift = o / P): the
    plane at P = 2 comes out as the pinhole image, and P = inf (parallel rays from the lens)
    blurs the plane at depth 2 by the same R = eta a / 2 as P = 1 does."""
    data, _ = _edge_scene(48, 16)
    pinhole = raytrace(scene_from_dict({**data, "lens": {"aperture_radius": 0.0}}, Path("."),
                                       "pinhole"), pixel_samples=16)[..., 3].mean(axis=0)
    aperture = data["lens"]["aperture_radius"]
    focused = raytrace(scene_from_dict({**data, "lens": {"aperture_radius": aperture,
                                                         "focus_distance": 2.0}}, Path("."),
                                       "focused"), lens_samples=16)[..., 3].mean(axis=0)
    assert np.abs(focused - pinhole).max() < 0.05  # box-filtered either way, 64 vs 16 rays
    near = raytrace(scene_from_dict(data, Path("."), "P=1"), lens_samples=64)[..., 3]
    far = raytrace(scene_from_dict({**data, "lens": {"aperture_radius": aperture,
                                                     "focus_distance": math.inf}}, Path("."),
                                   "P=inf"), lens_samples=64)[..., 3]
    assert np.abs(near.mean(axis=0) - far.mean(axis=0)).max() < 0.03


#: The default scene's pinhole silhouettes against the traced truth (160 x 120; the band: where
#: the truth's coverage changes within a pixel's 3 x 3 neighbourhood, its outline against the
#: sky; the truth from 64 stratified positions a pixel). Measured (llvmpipe): 24.6 dB with the
#: default two layers (the fringe composited over what lies behind it), 17.3 dB with
#: `layers = 1` (coverage >= 0.25 taken as opaque: every outline dilated), the pinhole frame
#: issue 12 was filed against.
SILHOUETTE_BAND_DB = 23.0
SILHOUETTE_GAIN_DB = 6.0


def test_pinhole_silhouettes_against_the_traced_truth(renderer):
    """The default pinhole frame resolves silhouette fringes as partial coverage over what lies
    behind them: its silhouette band is within SILHOUETTE_BAND_DB of the traced truth and at
    least SILHOUETTE_GAIN_DB better than the thresholded single layer's."""
    from scipy.ndimage import maximum_filter, minimum_filter

    from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene

    scene = apply_overrides(load_scene(DEFAULT_SCENE_PATH), width=160, height=120,
                            aperture_radius=0.0)
    truth = raytrace(scene, lens_samples=1, pixel_samples=64)
    coverage = truth[..., 3]
    band = maximum_filter(coverage, 3) - minimum_filter(coverage, 3) > 0.02
    assert band.sum() > 300

    def band_db(image: np.ndarray) -> float:
        return -10 * math.log10(float(((image - truth)[..., :3][band] ** 2).mean()))

    two_layers = band_db(renderer.render(scene))
    one_layer = band_db(renderer.render(apply_overrides(scene, layers=1)))
    print(f"silhouette band vs the traced truth: {two_layers:.2f} dB (layers = 1: "
          f"{one_layer:.2f} dB)")
    assert two_layers >= SILHOUETTE_BAND_DB
    assert two_layers >= one_layer + SILHOUETTE_GAIN_DB
