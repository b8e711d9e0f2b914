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


def test_focus_pull_moves_the_sharp_region(renderer, small_scene):
    """Focused near, the near red sphere is sharper than focused far (gradient energy)."""
    def sharpness(image, box):
        patch = image[box][..., :3].mean(axis=2)
        return float(np.abs(np.diff(patch, axis=0)).mean() + np.abs(np.diff(patch, axis=1)).mean())

    near_box = np.s_[26:44, 4:26]  # the near red sphere's silhouette at 64x48
    near = renderer.render(dofsplat.apply_overrides(small_scene, focus_distance=2.5,
                                                    aperture_radius=0.15))
    far = renderer.render(dofsplat.apply_overrides(small_scene, focus_distance=8.0,
                                                   aperture_radius=0.15))
    assert sharpness(near, near_box) > 1.3 * sharpness(far, near_box)
