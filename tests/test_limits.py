"""Will a frame fit (dofsplat.gl.limits): the image size against GL's limits and the memory its
targets take against the machine's, decided before any work."""

import pytest
from conftest import CARD_OVER_WALL, make_scene

from dofsplat.constants import DEFAULT_LAYER_CAP, OPAQUE_BLURRED_LAYERS
from dofsplat.errors import DofsplatError
from dofsplat.gl import limits
from dofsplat.scene.config import apply_overrides

LIMITS = {"GL_MAX_TEXTURE_SIZE": 8192, "GL_MAX_RENDERBUFFER_SIZE": 4096,
          "GL_MAX_VIEWPORT_DIMS": (16384, 2048)}


@pytest.mark.parametrize(("size", "reason"), [
    ((4096, 2048), None),
    ((8193, 100), "GL_MAX_TEXTURE_SIZE (8192x8192)"),
    ((5000, 100), "GL_MAX_RENDERBUFFER_SIZE (4096x4096)"),
    ((100, 2049), "GL_MAX_VIEWPORT_DIMS (16384x2048)"),
])
def test_size_limits(size, reason):
    error = limits.size_limit_error(*size, LIMITS)
    assert (error is None) if reason is None else (reason in error)


def test_frame_memory_counts_each_target():
    # 2 float32 layers (4 + 16 + 16 bytes each) and what they share (the peel mask's 4 + 4, the
    # group bounds' 16), the resolve target, the host's read-back
    assert limits.frame_memory_bytes(10, 10, 2, "float32", "splat") == 100 * (72 + 24 + 16 + 80)
    # float16 colour sums take 8 bytes a layer less; accum adds its float64 sum
    assert limits.frame_memory_bytes(10, 10, 2, "float16", "accum") == 100 * (56 + 24 + 16 + 80
                                                                             + 32)
    assert limits.frame_memory_bytes(10, 10, 1, "float32", "postfilter") == 100 * (36 + 24 + 16
                                                                                  + 80 + 24)
    # alpha compositing (captures): its two RGBA32F targets instead of layers, and under
    # "splat" the depth slabs' RGBA32F scratch targets (pinhole colour and depth, level 0's
    # sums and prepared fields and gathered colour two each, gathered depth, and at most two
    # targets' worth of coarser levels)
    assert limits.frame_memory_bytes(10, 10, 0, "float32", "accum",
                                     alpha_compositing=True) == 100 * (32 + 16 + 80 + 32)
    assert limits.frame_memory_bytes(10, 10, 0, "float32", "splat",
                                     alpha_compositing=True) == 100 * (32 + 208 + 16 + 80)
    # a blurred opaque view's pinhole front layer: a float32 layer and shared targets of its own,
    # whatever the layers' precision
    assert limits.frame_memory_bytes(10, 10, 3, "float16", "splat",
                                     pinhole_front=True) == 100 * (3 * 28 + 24 + 36 + 24 + 16 + 80)


def test_memory_check():
    assert limits.memory_error(2**30, 2**31) is None
    assert limits.memory_error(2**30, None) is None  # unknown: not refused
    reason = limits.memory_error(3 * 2**30, 2**29)
    assert "about 3.0 GiB" in reason and "the 512.0 MiB this machine has" in reason


def test_layers_at_most_follows_the_layer_budget():
    scene = make_scene(CARD_OVER_WALL)
    blurred = apply_overrides(scene, aperture_radius=0.05, focus_distance=2.0)
    assert limits.layers_at_most(scene, "splat") == 2  # opaque pinhole view
    assert limits.layers_at_most(blurred, "splat") == OPAQUE_BLURRED_LAYERS
    translucent = {**CARD_OVER_WALL, "model": [{**CARD_OVER_WALL["model"][0], "opacity": 0.5},
                                               *CARD_OVER_WALL["model"][1:]]}
    assert limits.layers_at_most(make_scene(translucent), "splat") == DEFAULT_LAYER_CAP
    assert limits.layers_at_most(blurred, "accum") == 2  # its lens views are pinhole views
    assert limits.layers_at_most(apply_overrides(blurred, layers=7), "splat") == 7


def test_available_memory_is_read_from_meminfo(tmp_path, monkeypatch):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       24683588 kB\nMemAvailable:    1000 kB\n")
    monkeypatch.setattr(limits, "MEMINFO", meminfo)
    assert limits.available_memory_bytes() == 1000 * 1024
    monkeypatch.setattr(limits, "MEMINFO", tmp_path / "absent")
    assert limits.available_memory_bytes() > 0  # os.sysconf's free pages


def test_renderer_refuses_a_frame_that_does_not_fit(renderer, monkeypatch):
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 2**19)
    # 2 layers and what they share, 192 bytes a pixel; a size no other test uses, so that the
    # shared renderer holds no targets of it (those would count as held already).
    scene = apply_overrides(make_scene(CARD_OVER_WALL), width=81, height=61)
    with pytest.raises(DofsplatError, match=r"^image size 81x61 needs about 0\.9 MiB .* 0\.5 MiB"):
        renderer.render(scene)


def test_targets_made_already_count_as_held(renderer, monkeypatch):
    """A second frame at the same size reuses the first one's targets: the machine's available
    memory no longer counts them, nor does the check."""
    scene = make_scene(CARD_OVER_WALL)
    # 80x60: 2 layers (36 bytes a pixel each), what they share (24) and the image (16) made
    renderer.render(scene)
    needed, held = 80 * 60 * (2 * 36 + 24 + 16 + 80), 80 * 60 * (2 * 36 + 24 + 16)
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: needed - held + 1)
    renderer.render(scene)
    with pytest.raises(DofsplatError, match=r"^image size 81x60 needs about"):
        renderer.render(apply_overrides(scene, width=81))
