"""The viewer's pure parts (no window): the choice of interaction level from measured times,
the reduced scene of a level, the CoC sign and the depth of field, the overlays' arrays, the
keyframes' batch spec, the nested TOML writer and the camera framed on an opened model."""

import itertools
import math
import tomllib

import numpy as np
import pytest

from dofsplat.batch.spec import apply_frame, frame_params, load_spec
from dofsplat.scene import RenderSettings, Scene
from dofsplat.scene.camera import Camera, Lens, coc_radius_px
from dofsplat.viewer import overlays
from dofsplat.viewer.focus import depth_of_field, signed_coc_px
from dofsplat.viewer.interaction import LEVELS, Level, LevelTimes, choose_level, level_scene
from dofsplat.viewer.keyframes import (
    differing_settings,
    is_batch_spec,
    spec_document,
    write_spec,
)
from dofsplat.viewer.opening import framed_camera, framed_lens
from dofsplat.viewer.toml_writer import dumps

# --- the interaction level ------------------------------------------------------------------

LADDER = (Level(1.0, None, None, None, 1.0), Level(0.5, None, 2.0, None, 0.25),
          Level(0.25, 1, 4.0, 1.0, 0.05), Level(0.125, 1, 8.0, 1.0, 0.01))


def test_choose_level_guesses_unmeasured_levels_from_the_full_image():
    # Only the full image measured (2000 ms): level 1 guessed 500, level 2 100, level 3 20.
    assert choose_level([2000.0, None, None, None], 100.0, LADDER) == 2
    assert choose_level([2000.0, None, None, None], 99.0, LADDER) == 3
    assert choose_level([2000.0, None, None, None], 600.0, LADDER) == 1
    # Nothing measured: the finest reduced level is tried.
    assert choose_level([None] * 4, 100.0, LADDER) == 1


def test_choose_level_trusts_measurements_over_guesses():
    # Level 2 measured slower than guessed: the next one; measured fast: the finer one tried.
    assert choose_level([2000.0, None, 150.0, None], 100.0, LADDER) == 3
    assert choose_level([2000.0, None, 20.0, None], 100.0, LADDER) == 1
    assert choose_level([2000.0, 90.0, 20.0, None], 100.0, LADDER) == 1
    # Nothing fits: the coarsest.
    assert choose_level([2000.0, 900.0, 400.0, 200.0], 100.0, LADDER) == 3
    # Never the full image, however fast it is.
    assert choose_level([10.0, None, None, None], 100.0, LADDER) == 1


def test_level_times_keep_the_median_of_the_last_three():
    times = LevelTimes(3)
    for ms in (100.0, 10.0, 12.0, 500.0, 11.0):
        times.add(1, ms)
    assert times.medians() == [None, 12.0, None]  # of 12, 500, 11: the outlier ignored
    times.add(1, 300.0)
    assert times.medians()[1] == 300.0  # of 500, 11, 300: two slow frames move it


def test_the_ladder_gets_cheaper():
    costs = [level.nominal_cost for level in LEVELS]
    assert costs[0] == 1.0 and all(a > b for a, b in itertools.pairwise(costs))


def test_level_scene_reduces_size_layers_and_detail():
    scene = Scene(camera=Camera(width=640, height=480),
                  render=RenderSettings(method="accum", layers=4, lod_footprint_px=0.5))
    reduced = level_scene(scene, Level(0.25, 1, 4.0, 0.9, 0.01))
    assert (reduced.camera.width, reduced.camera.height) == (160, 120)
    assert reduced.render.layers == 1 and reduced.render.lod_footprint_px == 4.0
    assert reduced.render.lod_bias == 0.9
    assert reduced.render.method == "splat"  # accum's fast image
    assert reduced.camera.position == scene.camera.position and reduced.lens == scene.lens
    # A level never raises what the scene asks for: fewer layers, a finer footprint stay.
    fine = Scene(render=RenderSettings(layers=1, lod_footprint_px=6.0, lod_bias=1.0,
                                       method="postfilter"))
    kept = level_scene(fine, Level(0.5, 2, 2.0, 0.5, 0.1))
    assert kept.render.layers == 1 and kept.render.lod_footprint_px == 6.0
    assert kept.render.lod_bias == 1.0
    assert kept.render.method == "postfilter"
    assert level_scene(Scene(camera=Camera(width=3, height=2)),
                       Level(0.1, None, None, None, 0.1)).camera.width == 1


# --- focus -------------------------------------------------------------------------------------


def test_signed_coc_is_the_thin_lens_radius_with_the_side():
    camera, lens = Camera(), Lens(aperture_radius=0.1, focus_distance=4.0)
    depth = np.array([1.0, 4.0, 9.0, np.nan])
    coc = signed_coc_px(depth, camera, lens)
    radius = coc_radius_px(depth[:3], camera, lens)
    assert coc[0] == pytest.approx(radius[0]) and coc[0] > 0  # in front of the focus plane
    assert coc[1] == 0.0
    assert coc[2] == pytest.approx(-radius[2]) and coc[2] < 0  # behind it
    assert np.isnan(coc[3])
    at_infinity = signed_coc_px(depth[:3], camera, Lens(aperture_radius=0.1))
    assert (at_infinity > 0).all()  # everything is in front of a focus at infinity


def test_depth_of_field_limits():
    camera = Camera(height=300, fov_y=40.0)
    lens = Lens(aperture_radius=0.05, focus_distance=3.0)
    near, far = depth_of_field(camera, lens, 1.0)
    # The CoC at both limits is the threshold; inside them it is less.
    assert coc_radius_px(near, camera, lens) == pytest.approx(1.0)
    assert coc_radius_px(far, camera, lens) == pytest.approx(1.0)
    assert coc_radius_px(np.linspace(near, far, 50)[1:-1], camera, lens).max() < 1.0
    # Focused at the hyperfocal distance or beyond: sharp to infinity.
    hyperfocal = camera.eta * lens.aperture_radius / 1.0
    assert depth_of_field(camera, Lens(0.05, hyperfocal * 1.01), 1.0)[1] == math.inf
    assert depth_of_field(camera, Lens(0.05), 1.0) == pytest.approx((hyperfocal, math.inf))
    assert depth_of_field(camera, Lens(0.0, 2.0), 1.0) == (0.0, math.inf)


# --- overlays ----------------------------------------------------------------------------------


def test_coc_colours_are_signed_and_saturate():
    rgb = overlays.coc_colours(np.array([[0.0, 8.0, 16.0, 40.0, -16.0, np.nan]]), 16.0)[0]
    assert rgb[0] == pytest.approx(overlays.FOCUS_COLOUR)
    assert rgb[1] == pytest.approx((overlays.FOCUS_COLOUR + overlays.FRONT_COLOUR) / 2)
    assert rgb[2] == pytest.approx(overlays.FRONT_COLOUR) == rgb[3]
    assert rgb[4] == pytest.approx(overlays.BEHIND_COLOUR)
    assert rgb[5] == pytest.approx(overlays.EMPTY_COLOUR)


def test_peaking_outlines_the_sharp_region():
    coc = np.full((6, 7), 5.0)
    coc[1:5, 2:6] = 0.2
    coc[0, 0] = np.nan
    sharp = overlays.in_focus(coc, 1.0)
    assert sharp.sum() == 16 and not sharp[0, 0]
    edge = overlays.outline(sharp)
    assert edge.sum() == 12 and not edge[2:4, 3:5].any()  # the ring, not the inside
    image = np.zeros((6, 7, 3))
    out = overlays.peaking(image, coc, 1.0)
    assert (out[edge] == overlays.PEAKING_COLOUR).all()
    assert out[2, 3] == pytest.approx(overlays.PEAKING_TINT * overlays.PEAKING_COLOUR)
    assert (out[~sharp] == 0).all()
    # The image's border is outside: a mask touching it is outlined there.
    assert overlays.outline(np.ones((3, 3), bool)).sum() == 8


def test_heat_map_ramp_and_split():
    diff = overlays.difference(np.full((1, 3, 4), 0.5), np.array([[[0.5] * 4, [0.4] * 4,
                                                                  [0.0] * 4]]))
    assert diff[0] == pytest.approx([0.0, 0.1, 0.5])
    heat = overlays.heat_colours(diff, 0.1)[0]
    assert heat[0] == pytest.approx(overlays.HEAT_RAMP[0])
    assert heat[1] == pytest.approx(overlays.HEAT_RAMP[-1]) == heat[2]
    small = np.arange(6).reshape(2, 3, 1)
    assert overlays.upscaled(small, (6, 4))[..., 0].tolist() == [[0, 0, 1, 1, 2, 2]] * 2 + [
        [3, 3, 4, 4, 5, 5]] * 2
    left, right = np.zeros((2, 4, 3)), np.ones((2, 4, 3))
    halves = overlays.split(left, right * 0.5, 2)[:, :, 0]
    assert halves.tolist() == [[0.0, 0.0, overlays.SPLIT_LINE_COLOUR[0], 0.5]] * 2


# --- keyframes as a batch spec -----------------------------------------------------------------


def _keyframes() -> list[Scene]:
    render = RenderSettings(method="splat", lod_bias=0.5, layers=3)
    first = Scene(camera=Camera(position=(0.0, 1.0, 4.0), look_at=(0.0, 0.5, 0.0), width=64,
                                height=48), lens=Lens(0.2, 4.0), render=render)
    second = Scene(camera=Camera(position=(1.0, 1.5, 3.0), look_at=(0.1, 0.5, 0.0),
                                 fov_y=30.0, width=64, height=48),
                   lens=Lens(0.1, math.inf, kappa=0.7), render=render)
    return [first, second, Scene(camera=first.camera, lens=Lens(0.3, 2.0), render=render)]


def test_spec_of_keyframes_puts_them_at_their_frames(tmp_path):
    keyframes = _keyframes()
    source = tmp_path / "source.toml"
    source.write_text('[[model]]\nshape = "sphere"\nradius = 0.5\n')
    spec_path, scene_path = write_spec(tmp_path / "shots.toml", keyframes, source, 5)
    assert scene_path == tmp_path / "shots-scene.toml" and is_batch_spec(spec_path)
    assert not is_batch_spec(scene_path)
    spec = load_spec(spec_path)
    assert spec.frames == 11 and spec.scene_path == scene_path
    assert spec.settings["layers"] == 3 and spec.settings["width"] == 64
    scene = Scene(camera=Camera(), render=RenderSettings())  # the spec's settings make it
    for k, frame in enumerate((0, 5, 10)):
        shown = apply_frame(scene, spec, frame_params(spec, frame), frame)
        for name in ("position", "look_at", "up", "fov_y"):  # the spline through the keys
            assert getattr(shown.camera, name) == pytest.approx(
                getattr(keyframes[k].camera, name), rel=1e-12, abs=1e-12)
        assert (shown.camera.width, shown.camera.height) == (64, 48)
        assert shown.lens.aperture_radius == pytest.approx(keyframes[k].lens.aperture_radius,
                                                           rel=1e-12)
        assert shown.lens.focus_distance == pytest.approx(keyframes[k].lens.focus_distance,
                                                          rel=1e-12)
        assert shown.lens.kappa == keyframes[k].lens.kappa
        assert shown.render == keyframes[k].render
    # Between keyframes the focus moves in dioptres, monotonically (a pull, no overshoot).
    inverse = [1 / apply_frame(scene, spec, frame_params(spec, f), f).lens.focus_distance
               for f in range(0, 6)]
    assert all(a > b for a, b in itertools.pairwise(inverse))
    with pytest.raises(Exception, match="no keyframes"):
        spec_document([], "s.toml", "f_#.exr")


def test_differing_settings_are_named():
    keyframes = _keyframes()
    assert differing_settings(keyframes) == []
    keyframes.append(Scene(camera=Camera(width=64, height=48),
                           render=RenderSettings(method="accum", layers=3, lod_bias=0.5)))
    assert differing_settings(keyframes) == ["method"]


def test_toml_writer_nested_tables_and_inline_tables_round_trip():
    doc = {"scene": "a.toml", "frames": 3,
           "animate": {"focus_distance": {"keys": [[0, 1.5], [2, math.inf]]},
                       "camera": {"interpolation": "smooth",
                                  "keys": [{"frame": 0, "position": [1.0, 2.0, 3.0]}]}},
           "inline": [[{"a": 1}]]}
    text = dumps(doc)
    assert "\n\n\n" not in text and "[animate]" not in text
    assert tomllib.loads(text) == doc


# --- a model opened on its own -------------------------------------------------------------------


def test_framed_camera_sees_the_whole_model():
    from dofsplat.scene import Model
    from dofsplat.surfels.shapes import make_shape

    ball = make_shape("sphere", radius=2.0, spacing=0.2)
    ball.position += np.array([10.0, 0.0, -5.0])
    scene = Scene(models=[Model("ball", ball)])
    camera = framed_camera(scene, Camera(width=200, height=100, fov_y=30.0))
    assert camera.look_at == pytest.approx((10.0, 0.0, -5.0), abs=0.05)
    eye = ball.position @ camera.view_matrix()[:3, :3].T + camera.view_matrix()[:3, 3]
    z = -eye[:, 2]
    assert (z > camera.near).all() and (z < camera.far).all()
    assert (np.abs(eye[:, 1] / z) * camera.eta < camera.height / 2).all()  # inside the image
    lens = framed_lens(scene, camera, Lens())
    distance = np.linalg.norm(np.subtract(camera.position, camera.look_at))
    assert lens.focus_distance == pytest.approx(distance)
    lo, hi = scene.bounds()
    back = coc_radius_px(distance + np.linalg.norm(hi - lo) / 2, camera, lens)
    assert back == pytest.approx(6.0, rel=0.05)


def test_a_model_opened_on_its_own_is_written_as_a_scene_with_that_model(tmp_path):
    from dofsplat.scene.loading import load_scene
    from dofsplat.surfels.ply import write_surfel_ply
    from dofsplat.surfels.shapes import make_shape
    from dofsplat.viewer.toml_writer import write_scene_toml

    (tmp_path / "models").mkdir()
    ball = tmp_path / "models" / "ball.ply"
    write_surfel_ply(ball, make_shape("sphere", radius=0.3, spacing=0.05))
    view = Scene(camera=Camera(position=(0.0, 0.0, 2.0), look_at=(0.0, 0.0, 0.0)),
                 lens=Lens(0.01, 2.0))
    (tmp_path / "out").mkdir()
    path = write_scene_toml(tmp_path / "out" / "view.toml", view, ball)
    loaded = load_scene(path)
    assert loaded.camera == view.camera and loaded.lens == view.lens
    assert [len(m.surfels) for m in loaded.models] == [len(make_shape("sphere", radius=0.3,
                                                                      spacing=0.05))]
