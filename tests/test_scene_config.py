"""Scene TOML: every validation rule names the file and the dotted key; defaults; lens forms;
model transforms; the shipped scenes; CLI overrides; the generated schema table."""

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from plyfile import PlyData, PlyElement

from dofsplat.constants import MAX_LAYERS
from dofsplat.errors import DofsplatError, DofsplatWarning
from dofsplat.scene import Lens, RenderSettings, Scene
from dofsplat.scene.camera import Camera, coc_radius_px
from dofsplat.scene.config import (
    DEFAULT_SCENE_PATH,
    SCHEMA,
    apply_overrides,
    load_scene,
    rotation_matrix,
    scene_from_dict,
    schema_markdown,
    transform_surfels,
)
from dofsplat.surfels import shapes

REPO = Path(__file__).resolve().parents[1]
SRC = "scene.toml"


def parse(text: str, base_dir: Path = REPO) -> Scene:
    return scene_from_dict(tomllib.loads(text), base_dir, SRC)


def error_of(text: str, base_dir: Path = REPO) -> str:
    with pytest.raises(DofsplatError) as info:
        parse(text, base_dir)
    message = str(info.value)
    assert "\n" not in message
    return message


SMALL_PLANE = 'shape = "plane"\nsize = [0.2, 0.2]\nspacing = 0.05\n'


# --- validation: every rule names the file and the dotted key --------------------------------

BAD_SCENES = [
    # sections and keys
    ("[camra]\nfov_y = 40.0", "unknown section 'camra'"),
    ("title = 'x'", "unknown section 'title'"),
    ("[camera]\nfovy = 40.0", "unknown key 'camera.fovy'"),
    ("camera = 3", "'camera' must be a table"),
    # camera
    ("[camera]\nfov_y = '40'", "'camera.fov_y' must be a number"),
    ("[camera]\nfov_y = true", "'camera.fov_y' must be a number (got true)"),
    ("[camera]\nfov_y = 0.0", "'camera.fov_y' must be > 0 (got 0.0)"),
    ("[camera]\nfov_y = 180", "'camera.fov_y' must be < 180 (got 180)"),
    ("[camera]\nfov_y = nan", "'camera.fov_y' must be a number (got nan)"),
    ("[camera]\nwidth = 320.0", "'camera.width' must be an integer (got 320.0)"),
    ("[camera]\nwidth = 0", "'camera.width' must be > 0 (got 0)"),
    ("[camera]\nheight = 20000", "'camera.height' must be <= 16384 (got 20000)"),
    ("[camera]\nposition = [1.0, 2.0]", "'camera.position' must be a list of 3 numbers"),
    ("[camera]\nposition = 1.0", "'camera.position' must be a list of 3 numbers"),
    ("[camera]\nposition = [1, 'a', 3]", "'camera.position[1]' must be a number"),
    ("[camera]\nlook_at = [0, false, 0]", "'camera.look_at[1]' must be a number"),
    ("[camera]\nlook_at = [0, 0, 0]", "'camera.look_at' must differ from camera.position"),
    ("[camera]\nup = [0, 0, 0]", "'camera.up' must not be all zeros"),
    ("[camera]\nup = [0, 0, 2]", "'camera.up' must not be parallel"),
    ("[camera]\nnear = 0.0", "'camera.near' must be > 0"),
    ("[camera]\nnear = 1.0\nfar = 0.5", "'camera.far' must be > camera.near"),
    ("[camera]\nfar = inf", "'camera.far' must be finite (got inf)"),
    # lens
    ("[lens]\naperture_radius = -1.0", "'lens.aperture_radius' must be >= 0 (got -1.0)"),
    ("[lens]\naperture_radius = '0.1'", "'lens.aperture_radius' must be a number"),
    ("[lens]\naperture = 0.1", "unknown key 'lens.aperture'"),
    ("[lens]\nf_number = 2.8", "'lens.f_number' needs lens.focal_length"),
    ("[lens]\nfocal_length = 0.05", "'lens.focal_length' needs lens.f_number"),
    ("[lens]\naperture_radius = 0.1\nf_number = 2.0\nfocal_length = 0.05",
     "'lens.f_number' cannot be combined with lens.aperture_radius"),
    ("[lens]\nf_number = 0\nfocal_length = 0.05", "'lens.f_number' must be > 0"),
    ("[lens]\nf_number = 2.0\nfocal_length = -0.05", "'lens.focal_length' must be > 0"),
    ("[lens]\nfocus_distance = 0.0", "'lens.focus_distance' must be > 0"),
    ("[lens]\nfocus_distance = -inf", "'lens.focus_distance' must be > 0 (got -inf)"),
    ("[lens]\nkappa = 0.0", "'lens.kappa' must be > 0"),
    ("lens = 1", "'lens' must be a table"),
    # render
    ("[render]\nshading = 'flat'", "'render.shading' must be one of \"unlit\", \"phong\""),
    ("[render]\nmethod = 'raytrace'", "'render.method' must be one of"),
    ("[render]\nmethod = 1", "'render.method' must be one of"),
    ("[render]\nsamples = 0", "'render.samples' must be >= 1"),
    ("[render]\nsamples = 8.5", "'render.samples' must be an integer"),
    ("[render]\nlayers = 0", "'render.layers' must be >= 1"),
    (f"[render]\nlayers = {MAX_LAYERS + 1}", f"'render.layers' must be <= {MAX_LAYERS}"),
    ("[render]\nprefilter_variance = -0.1", "'render.prefilter_variance' must be >= 0"),
    ("[render]\nambient = -1.0", "'render.ambient' must be >= 0"),
    ("[render]\nbackground = [0, 0]", "'render.background' must be a list of 3 numbers"),
    ("[render]\nbackground = [-1, 0, 0]", "'render.background[0]' must be >= 0"),
    # lights
    ("[[light]]\nposition = [0, 1, 0]\ndirection = [0, -1, 0]", "'light[0]' needs exactly one"),
    ("[[light]]\ncolor = [1, 1, 1]", "'light[0]' needs exactly one"),
    ("[[light]]\ndirection = [0, 0, 0]", "'light[0].direction' must not be all zeros"),
    ("[[light]]\ndirection = [0, -1, 0]\n[[light]]\ndirection = [0, -1, 0]\ncolor = [1, -1, 1]",
     "'light[1].color[1]' must be >= 0"),
    ("[[light]]\ndirection = [0, -1, 0]\nintensity = -2.0", "'light[0].intensity' must be >= 0"),
    ("[[light]]\ndirection = [0, -1, 0]\ncolour = [1, 1, 1]",
     "unknown key 'light[0].colour' (did you mean 'color'?)"),
    ("[light]\ndirection = [0, -1, 0]", "'light' must be an array of tables"),
    # models
    ("[[model]]\nscale = 2.0", "'model[0]' needs exactly one of 'file'"),
    ("[[model]]\nfile = 'x.ply'\nshape = 'plane'", "'model[0]' needs exactly one of 'file'"),
    ("[[model]]\nshape = 'cone'", "'model[0].shape' must be one of"),
    ("[[model]]\nfile = 'x.ply'\nsize = [1, 1]", "'model[0].size' is only valid with 'shape'"),
    ("[[model]]\nfile = 'x.ply'\nspacing = 0.1", "'model[0].spacing' is only valid with 'shape'"),
    (f"[[model]]\n{SMALL_PLANE}\n[[model]]\nshape = 'sphere'\nsize = [1, 1]",
     "'model[1].size' is not a parameter of shape \"sphere\""),
    ("[[model]]\nshape = 'plane'\nradius = 1.0", "'model[0].radius' is not a parameter"),
    ("[[model]]\nshape = 'plane'\nsize = [1, 1, 1]",
     "'model[0].size' must be a list of 2 numbers for shape \"plane\""),
    ("[[model]]\nshape = 'box'\nsize = [1, 1]",
     "'model[0].size' must be a list of 3 numbers for shape \"box\""),
    ("[[model]]\nshape = 'box'\nsize = [1, 0, 1]", "'model[0].size[1]' must be > 0"),
    ("[[model]]\nshape = 'sphere'\nradius = -1.0", "'model[0].radius' must be > 0"),
    ("[[model]]\nshape = 'plane'\nspacing = 0.0", "'model[0].spacing' must be > 0"),
    ("[[model]]\nshape = 'plane'\nspacing = 1e-6", "'model[0]' cannot build shape"),
    ("[[model]]\nshape = 'plane'\npattern = 'stripes'", "'model[0].pattern' must be one of"),
    ("[[model]]\nshape = 'plane'\npattern_scale = 0", "'model[0].pattern_scale' must be > 0"),
    ("[[model]]\nshape = 'plane'\ncolor2 = [0, 0, 2]", "'model[0].color2[2]' must be <= 1"),
    ("[[model]]\nshape = 'plane'\nseed = -1", "'model[0].seed' must be >= 0"),
    ("[[model]]\nshape = 'plane'\nseed = 1.5", "'model[0].seed' must be an integer"),
    ("[[model]]\nshape = 'plane'\ncolour = [1, 0, 0]", "unknown key 'model[0].colour'"),
    (f"[[model]]\n{SMALL_PLANE}translate = 'up'", "'model[0].translate' must be a list of 3"),
    (f"[[model]]\n{SMALL_PLANE}rotate_deg = [0, 90]", "'model[0].rotate_deg' must be a list"),
    (f"[[model]]\n{SMALL_PLANE}scale = 0.0", "'model[0].scale' must be > 0"),
    (f"[[model]]\n{SMALL_PLANE}scale = true", "'model[0].scale' must be a number (got true)"),
    (f"[[model]]\n{SMALL_PLANE}opacity = 1.5", "'model[0].opacity' must be <= 1"),
    (f"[[model]]\n{SMALL_PLANE}color = [2, 0, 0]", "'model[0].color[0]' must be <= 1"),
    (f"[[model]]\n{SMALL_PLANE}two_sided = 1", "'model[0].two_sided' must be true or false"),
    (f"[[model]]\n{SMALL_PLANE}specular = -1.0", "'model[0].specular' must be >= 0"),
    (f"[[model]]\n{SMALL_PLANE}shininess = 0.0", "'model[0].shininess' must be > 0"),
    (f"[[model]]\n{SMALL_PLANE}name = ''", "'model[0].name' must be a non-empty string"),
    ("model = 3", "'model' must be an array of tables"),
]


@pytest.mark.parametrize(("text", "expected"), BAD_SCENES, ids=[e for _, e in BAD_SCENES])
def test_invalid_scene_is_one_line_naming_file_and_key(text, expected):
    message = error_of(text)
    assert message.startswith(f"{SRC}: "), message
    assert expected in message, message


def test_error_message_format_is_exact():
    assert error_of("[lens]\naperture_radius = -1.0") == (
        "scene.toml: 'lens.aperture_radius' must be >= 0 (got -1.0)"
    )
    assert error_of("[camera]\nfovy = 40.0").startswith("scene.toml: unknown key 'camera.fovy'")


def test_missing_model_file_names_the_model_file_and_the_scene(tmp_path):
    message = error_of("[[model]]\nfile = 'nowhere.ply'", tmp_path)
    assert message.startswith(f"{SRC}: 'model[0].file'")
    assert str(tmp_path / "nowhere.ply") in message


# --- files ---------------------------------------------------------------------------------


def test_load_scene_names_the_file_in_errors(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[camera]\nwidth = -3\n")
    with pytest.raises(DofsplatError, match=re.escape(f"{path}: 'camera.width' must be > 0")):
        load_scene(path)


def test_toml_syntax_error_is_one_line_naming_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[camera\nwidth = 3\n")
    with pytest.raises(DofsplatError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: TOML syntax error") and "\n" not in message


def test_missing_scene_file_is_one_line(tmp_path):
    with pytest.raises(DofsplatError, match="not found"):
        load_scene(tmp_path / "missing.toml")


def test_load_scene_records_its_path(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[camera]\nwidth = 64\nheight = 48\n")
    with pytest.warns(DofsplatWarning, match="no \\[\\[model\\]\\]: the image is the background"):
        scene = load_scene(path)
    assert scene.path == path and scene.camera.width == 64


# --- defaults and values ------------------------------------------------------------------


def test_empty_scene_takes_every_default():
    scene = parse("")
    assert scene.camera == Camera()
    assert scene.lens == Lens() and scene.lens.is_pinhole
    assert scene.render == RenderSettings()
    assert scene.lights == [] and scene.models == []


def test_partial_sections_keep_the_other_defaults():
    scene = parse("[camera]\nwidth = 64\n[render]\nsamples = 9\n[lens]\naperture_radius = 0.1")
    assert scene.camera == dataclasses.replace(Camera(), width=64)
    assert scene.render == dataclasses.replace(RenderSettings(), samples=9)
    assert scene.lens == Lens(aperture_radius=0.1)  # focus at infinity by default
    assert math.isinf(scene.lens.focus_distance)


def test_values_are_read_and_converted():
    scene = parse(
        "[camera]\nposition = [1, 2, 3]\nlook_at = [0, 0, 0]\nfov_y = 50\n"
        "[render]\nshading = 'phong'\nmethod = 'accum'\nlayers = 3\nbackground = [0.5, 0, 1]\n"
        "[[light]]\nposition = [0, 5, 0]\nintensity = 2\n"
        "[[light]]\ndirection = [0, -1, 0]\ncolor = [1, 0.5, 0]\n"
    )
    assert scene.camera.position == (1.0, 2.0, 3.0) and isinstance(scene.camera.fov_y, float)
    assert scene.render.shading == "phong" and scene.render.method == "accum"
    assert scene.render.layers == 3 and scene.render.background == (0.5, 0.0, 1.0)
    assert scene.lights[0].position == (0.0, 5.0, 0.0) and scene.lights[0].direction is None
    assert scene.lights[0].intensity == 2.0
    assert scene.lights[1].direction == (0.0, -1.0, 0.0) and scene.lights[1].color == (1, 0.5, 0)


def test_f_number_form_gives_the_aperture_radius():
    lens = parse("[lens]\nf_number = 2.0\nfocal_length = 0.1\nfocus_distance = 3.0").lens
    assert lens.aperture_radius == pytest.approx(0.1 / (2 * 2.0))
    assert lens.focus_distance == 3.0


def test_focus_at_infinity():
    lens = parse("[lens]\naperture_radius = 0.1\nfocus_distance = inf\nkappa = 0.7").lens
    assert math.isinf(lens.focus_distance) and lens.inverse_focus == 0.0 and lens.kappa == 0.7


def test_focus_inf_as_a_string_is_infinity_too():
    assert math.isinf(parse('[lens]\nfocus_distance = "inf"').lens.focus_distance)
    with pytest.raises(DofsplatError, match=r"'lens.focus_distance' must be a number or inf "
                                            r"\(got \"far\"\)"):
        parse('[lens]\nfocus_distance = "far"')


# --- models and transforms ---------------------------------------------------------------


def _write_ply(path: Path) -> None:
    """A tiny 3x3 surfel patch with normals, colours and radii."""
    g = np.stack(np.meshgrid(np.arange(3) * 0.1, np.arange(3) * 0.1), -1).reshape(-1, 2)
    rows = np.zeros(9, dtype=[(n, "f4") for n in ("x", "y", "z", "nx", "ny", "nz", "radius")]
                    + [(c, "u1") for c in ("red", "green", "blue")])
    rows["x"], rows["y"], rows["nz"], rows["radius"] = g[:, 0], g[:, 1], 1.0, 0.1
    rows["red"], rows["green"], rows["blue"] = 255, 128, 0
    PlyData([PlyElement.describe(rows, "vertex")], text=True).write(str(path))


def test_file_model_is_read_relative_to_the_scene_and_transformed(tmp_path):
    (tmp_path / "sub").mkdir()
    _write_ply(tmp_path / "sub" / "patch.ply")
    plain = parse("[[model]]\nfile = 'sub/patch.ply'", tmp_path).models[0]
    moved = parse(
        "[[model]]\nfile = 'sub/patch.ply'\ntranslate = [1, 2, 3]\nrotate_deg = [0, 90, 0]\n"
        "scale = 2.0\ncolor = [0, 0, 1]\nopacity = 0.5\ntwo_sided = true\nspecular = 0.3\n"
        "shininess = 8",
        tmp_path,
    ).models[0]
    assert plain.name == "patch" and len(plain.surfels) == 9
    assert plain.surfels.area is not None
    r = rotation_matrix((0.0, 90.0, 0.0))
    expected = 2.0 * plain.surfels.position @ r.T + [1, 2, 3]
    np.testing.assert_allclose(moved.surfels.position, expected, atol=1e-9)
    np.testing.assert_allclose(moved.surfels.normal, np.tile([1.0, 0, 0], (9, 1)), atol=1e-6)
    np.testing.assert_allclose(moved.surfels.radius, 2.0 * plain.surfels.radius, rtol=1e-6)
    np.testing.assert_allclose(moved.surfels.area, 4.0 * plain.surfels.area, rtol=1e-6)
    np.testing.assert_array_equal(moved.surfels.color, np.tile([0.0, 0, 1], (9, 1)))
    assert (moved.opacity, moved.two_sided, moved.specular, moved.shininess) == (
        0.5, True, 0.3, 8.0)


def test_bad_model_file_error_names_the_scene_model_and_row(tmp_path):
    rows = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    rows["x"] = [0.0, 1.0, np.nan, 3.0]
    PlyData([PlyElement.describe(rows, "vertex")], text=True).write(str(tmp_path / "bad.ply"))
    message = error_of("[[model]]\nfile = 'bad.ply'", tmp_path)
    assert message.startswith(f"{SRC}: model[0]: {tmp_path / 'bad.ply'}")
    assert "row 2" in message


def test_shape_model_transform_applies_scale_then_rotation_then_translation():
    text = f"[[model]]\n{SMALL_PLANE}"
    plain = parse(text).models[0].surfels
    moved = parse(text + "translate = [1, 0, -2]\nrotate_deg = [90, 0, 0]\nscale = 3.0")
    s = moved.models[0].surfels
    rx90 = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # +y -> +z, +z -> -y
    np.testing.assert_allclose(s.position, 3.0 * plain.position @ rx90.T + [1, 0, -2],
                               atol=1e-9)
    np.testing.assert_allclose(s.normal, np.tile([0.0, 0, 1], (len(s), 1)), atol=1e-6)
    np.testing.assert_allclose(s.radius, 3.0 * 0.05, rtol=1e-6)
    np.testing.assert_allclose(s.area, 9.0 * plain.area, rtol=1e-6)


@pytest.mark.parametrize(("angles", "vector", "expected"), [
    ((90, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((0, 90, 0), (1, 0, 0), (0, 0, -1)),
    ((0, 0, 90), (1, 0, 0), (0, 1, 0)),
    # order: about x first, then y (+y -> +z -> +x); y first would give +z
    ((90, 90, 0), (0, 1, 0), (1, 0, 0)),
    ((90, 0, 90), (0, 0, 1), (1, 0, 0)),  # +z -> -y (x) -> +x (z)
])
def test_rotation_is_xyz_euler_in_degrees(angles, vector, expected):
    np.testing.assert_allclose(rotation_matrix(angles) @ vector, expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    angles=st.tuples(*[st.floats(-360, 360)] * 3),
    scale=st.floats(0.01, 100),
    translate=st.tuples(*[st.floats(-100, 100)] * 3),
)
def test_transform_is_a_similarity(angles, scale, translate):
    """Distances scale by s, normals stay unit and keep their angle to the surface offsets."""
    base = shapes.sphere(radius=1.0, spacing=0.5)
    moved = transform_surfels(base, translate, angles, scale)
    d0 = np.linalg.norm(base.position[1:] - base.position[0], axis=1)
    d1 = np.linalg.norm(moved.position[1:] - moved.position[0], axis=1)
    np.testing.assert_allclose(d1, scale * d0, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(moved.normal, axis=1), 1.0, atol=1e-6)
    centre = np.asarray(translate)
    outward = np.einsum("ij,ij->i", moved.normal, moved.position - centre)
    np.testing.assert_allclose(outward, scale, rtol=1e-5)


def test_shape_keys_reach_the_shape():
    text = ("[[model]]\nshape = 'sphere'\nradius = 0.3\nspacing = 0.03\npattern = 'checker'\n"
            "color = [1, 0, 0]\ncolor2 = [0, 0, 1]\npattern_scale = 0.5\nseed = 4\n"
            "name = 'ball'")
    model = parse(text).models[0]
    expected = shapes.sphere(radius=0.3, spacing=0.03, pattern="checker", color=(1, 0, 0),
                             color2=(0, 0, 1), pattern_scale=0.5, seed=4)
    assert model.name == "ball"
    np.testing.assert_array_equal(model.surfels.position, expected.position)
    np.testing.assert_array_equal(model.surfels.color, expected.color)
    assert parse("[[model]]\nshape = 'box'\nsize = [1, 1, 1]\nspacing = 0.1").models[0].name \
        == "box"


def test_shape_defaults_come_from_the_shapes_module():
    s = parse("[[model]]\nshape = 'sphere'\nspacing = 0.05").models[0].surfels
    np.testing.assert_allclose(np.linalg.norm(s.position, axis=1), shapes.DEFAULT_SPHERE_RADIUS)
    np.testing.assert_allclose(s.color, np.tile(shapes.DEFAULT_COLOR, (len(s), 1)), rtol=1e-6)


# --- shipped scenes ------------------------------------------------------------------------


def _visible_max_coc(scene: Scene) -> float:
    cam, view = scene.camera, scene.camera.view_matrix()
    worst = 0.0
    for model in scene.models:
        eye = model.surfels.position @ view[:3, :3].T + view[:3, 3]
        z = -eye[:, 2]
        x = cam.width / 2 + cam.eta * eye[:, 0] / z
        y = cam.height / 2 - cam.eta * eye[:, 1] / z
        vis = (z > cam.near) & (abs(x - cam.width / 2) < cam.width / 2) \
            & (abs(y - cam.height / 2) < cam.height / 2)
        if vis.any():
            worst = max(worst, float(coc_radius_px(z[vis], cam, scene.lens).max()))
    return worst


@pytest.fixture(scope="module")
def default_scene() -> Scene:
    return load_scene(DEFAULT_SCENE_PATH)


def test_default_scene_path_is_the_repository_scene():
    assert DEFAULT_SCENE_PATH == REPO / "scenes" / "default.toml"


def test_default_scene_loads_and_shows_dof(default_scene):
    scene = default_scene
    assert 150_000 <= scene.surfel_count <= 300_000
    assert scene.render.shading == "phong" and len(scene.lights) >= 1
    assert not scene.lens.is_pinhole
    assert 10.0 <= _visible_max_coc(scene) <= 20.0
    assert all(np.all(m.surfels.area > 0) for m in scene.models)


def test_foreground_background_scene(tmp_path):
    scene = load_scene(REPO / "scenes" / "foreground_background.toml")
    assert scene.surfel_count <= 60_000
    wall, _card = scene.models
    z_wall = -(wall.surfels.position @ scene.camera.view_matrix()[:3, :3].T)[:, 2]
    assert np.allclose(coc_radius_px(z_wall, scene.camera, scene.lens), 0.0, atol=0.1)
    assert 8.0 <= _visible_max_coc(scene) <= 12.0


# --- overrides ----------------------------------------------------------------------------


def test_apply_overrides_replaces_only_what_is_given(default_scene):
    scene = apply_overrides(default_scene, width=64, height=48, aperture_radius=0.0,
                            focus_distance=math.inf, kappa=0.25, method="accum", samples=5,
                            layers=2, prefilter_variance=1.0, shading="unlit")
    assert (scene.camera.width, scene.camera.height) == (64, 48)
    assert scene.camera.fov_y == default_scene.camera.fov_y
    assert scene.lens == Lens(0.0, math.inf, 0.25)
    assert scene.render == dataclasses.replace(
        default_scene.render, method="accum", samples=5, layers=2, prefilter_variance=1.0,
        shading="unlit")
    assert default_scene.camera.width == 400  # the original is untouched
    assert scene.models == default_scene.models and scene.models is not default_scene.models


def test_apply_overrides_skips_none():
    scene = parse("")
    assert apply_overrides(scene, width=None, method=None) == scene


@pytest.mark.parametrize(("overrides", "expected"), [
    ({"width": 0}, "override: 'width' must be > 0 (got 0)"),
    ({"height": 1.5}, "override: 'height' must be an integer"),
    ({"aperture_radius": -0.1}, "override: 'aperture_radius' must be >= 0"),
    ({"focus_distance": 0.0}, "override: 'focus_distance' must be > 0"),
    ({"kappa": "big"}, "override: 'kappa' must be a number"),
    ({"method": "raytrace"}, "override: 'method' must be one of"),
    ({"samples": 0}, "override: 'samples' must be >= 1"),
    ({"layers": MAX_LAYERS + 1}, f"override: 'layers' must be <= {MAX_LAYERS}"),
    ({"prefilter_variance": -1.0}, "override: 'prefilter_variance' must be >= 0"),
    ({"shading": "flat"}, "override: 'shading' must be one of"),
    ({"fov": 30.0}, "override: unknown override 'fov'"),
])
def test_apply_overrides_rejects_bad_values(overrides, expected):
    with pytest.raises(DofsplatError) as info:
        apply_overrides(parse(""), **overrides)
    assert str(info.value).startswith(expected), str(info.value)


# --- schema documentation ----------------------------------------------------------------


def test_schema_markdown_lists_every_key_once():
    table = schema_markdown()
    for section, keys in SCHEMA.items():
        for key in keys:
            assert table.count(f"| `{section}.{key}` |") == 1, f"{section}.{key}"
    assert "| `inf` |" in table  # focus_distance's default, as written in TOML


def test_schema_markdown_rows_have_four_cells():
    for line in schema_markdown().splitlines():
        cells = re.split(r"(?<!\\)\|", line)
        assert len(cells) == 6, line  # leading and trailing empty strings + 4 cells


def test_schema_defaults_match_the_dataclasses():
    """The schema takes its defaults from the dataclasses; loading {} must rebuild them."""
    assert SCHEMA["camera"]["fov_y"].default == Camera().fov_y
    assert SCHEMA["lens"]["kappa"].default == Lens().kappa
    assert SCHEMA["render"]["samples"].default == RenderSettings().samples
