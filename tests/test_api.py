"""The Python API: load_scene, render with overrides, a Renderer reused across frames."""

import numpy as np
import pytest

import dofsplat


@pytest.fixture(scope="module")
def small_scene():
    return dofsplat.apply_overrides(dofsplat.load_scene(dofsplat.DEFAULT_SCENE_PATH),
                                    width=64, height=48)


def test_render_returns_linear_rgba(small_scene):
    image = dofsplat.render(small_scene, aperture_radius=0.1, method="splat")
    assert image.shape == (48, 64, 4) and image.dtype == np.float32
    assert np.isfinite(image).all() and image[..., :3].std() > 0.01


def test_overrides_are_validated(small_scene):
    with pytest.raises(dofsplat.DofsplatError, match="aperture_radius"):
        dofsplat.render(small_scene, aperture_radius=-1.0)
    with pytest.raises(dofsplat.DofsplatError, match="unknown override"):
        dofsplat.render(small_scene, aperture=1.0)


def test_renderer_keeps_uploaded_splats_across_lens_changes(renderer, small_scene):
    renderer.render(small_scene)
    geometry = renderer._geometry
    for focus in (2.0, 4.0, 8.0):
        image = renderer.render(dofsplat.apply_overrides(small_scene, focus_distance=focus))
        assert renderer._geometry is geometry  # no re-upload: same models, new lens
        assert np.isfinite(image).all()
    renderer.render(dofsplat.apply_overrides(small_scene, lod=False))
    assert renderer._geometry is not geometry  # a different splat set (level 0 only)



@pytest.mark.parametrize("method", ["splat", "accum"])
def test_render_is_its_views_by_the_public_per_view_api(renderer, small_scene, method):
    """render() is the average of render_view() over views(), with render_stats() for stats:
    what a caller rendering view by view (the viewer's progressive accum) gets."""
    scene = dofsplat.apply_overrides(small_scene, aperture_radius=0.1, method=method, samples=3)
    image = renderer.render(scene)
    stats = dict(renderer.stats)
    views = renderer.views(scene)
    assert len(views) == (3 if method == "accum" else 1)
    total, layers = np.zeros(image.shape), 0
    for view in views:
        view_image, used = renderer.render_view(scene, view)
        assert view_image.shape == image.shape and view_image.dtype == np.float32
        total += view_image
        layers = max(layers, used)
    np.testing.assert_array_equal((total / len(views)).astype(np.float32), image)
    assert renderer.render_stats(scene, method, views, stats["frame_ms"], layers) == stats

def test_focus_pull_moves_the_sharp_region(renderer):
    """Focused near, the near red sphere's silhouette is sharp and the far blue sphere blurred;
    focused far, the other way round (the steepest edge along a row through each)."""
    scene = dofsplat.apply_overrides(dofsplat.load_scene(dofsplat.DEFAULT_SCENE_PATH),
                                     width=128, height=96, aperture_radius=0.2)

    def steepest(image, row, cols, channel):
        return float(np.abs(np.diff(image[row, cols, channel])).max())

    near = renderer.render(dofsplat.apply_overrides(scene, focus_distance=2.5))
    far = renderer.render(dofsplat.apply_overrides(scene, focus_distance=7.5))
    red_edge = (64, slice(30, 60), 0)  # the near sphere's right silhouette (red channel)
    blue = (36, slice(30, 60), 2)  # across the far sphere (blue channel)
    assert steepest(near, *red_edge) > 1.5 * steepest(far, *red_edge)
    assert steepest(far, *blue) > 1.5 * steepest(near, *blue)


@pytest.mark.parametrize("suffix", [".png", ".exr"])
def test_save_image_writes_by_extension(tmp_path, small_scene, suffix):
    from dofsplat.image_io import read_image

    image = dofsplat.render(small_scene)
    path = dofsplat.save_image(tmp_path / f"a{suffix}", image)
    back = read_image(path)
    if suffix == ".png":  # sRGB 8-bit RGB, decoded back to linear
        assert back.shape == (48, 64, 3)
        np.testing.assert_allclose(back, np.clip(image[..., :3], 0, 1), atol=0.02)
    else:  # linear float RGBA as rendered
        np.testing.assert_array_equal(back, image)
    assert [p.name for p in tmp_path.iterdir()] == [f"a{suffix}"]  # no temporary left


def test_save_image_fails_in_one_line_leaving_nothing(tmp_path):
    with pytest.raises(dofsplat.DofsplatError, match=r"a\.tif: unsupported image extension"):
        dofsplat.save_image(tmp_path / "a.tif", np.zeros((2, 2, 4), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_version_is_the_package_version():
    import tomllib
    from pathlib import Path

    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert dofsplat.__version__ == pyproject["project"]["version"]
