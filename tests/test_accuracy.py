"""The fast method against the lens-sampling ground truth (accum, N = 256).

What the thresholds rest on: the fast method blurs each splat by the lens's disc (the default
kernel; an anisotropic footprint's disc is approximated, see docs/design-notes.md), and
partial occlusion is approximated by layers; the measured PSNRs are printed (pytest -s) and the
thresholds sit a couple of dB below them.
"""

import dataclasses

import pytest
from conftest import psnr
from truth import accum_truth

from dofsplat.scene.config import DEFAULT_SCENE_PATH, apply_overrides, load_scene

CASES = {
    # scene file, overrides, minimum PSNR (dB) against accum N = 256
    "default": (DEFAULT_SCENE_PATH, {"width": 200, "height": 150}, 30.0),
    "foreground_background": (DEFAULT_SCENE_PATH.parent / "foreground_background.toml", {}, 39.0),
}


@pytest.mark.parametrize("name", CASES)
def test_fast_method_close_to_accum(renderer, name):
    path, overrides, minimum = CASES[name]
    scene = apply_overrides(load_scene(path), **overrides)
    assert scene.lens.aperture_radius > 0
    truth = accum_truth(renderer, scene, samples=256)
    fast = renderer.render(scene, method="splat")
    pinhole = renderer.render(dataclasses.replace(scene, lens=dataclasses.replace(
        scene.lens, aperture_radius=0.0)))
    fast_db, pinhole_db = psnr(fast, truth), psnr(pinhole, truth)
    print(f"{name}: splat vs accum(256) {fast_db:.2f} dB; pinhole vs accum {pinhole_db:.2f} dB")
    assert fast_db >= minimum
    assert fast_db > pinhole_db + 3.0  # the blur is really there, and really right
