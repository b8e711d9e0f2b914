"""Measure the rules for compositing CoC-blurred capture splats (issue 15: "the fast method
beats postfilter where a blurred edge hides a background"; docs/captures.md).

On each sample capture scene at a largest CoC radius of 8 and 32 px (the aperture solved as in
tools/bench_captures.py), and on scenes/partial_occlusion.toml with both planes as flat-Gaussian
captures (its own lens; also over the band where the card's blurred edge lies over the wall),
it prints the PSNR against "accum" with 256 lens samples of, on the GPU:

- ``splat``: the fast method as built: depth slabs (dofsplat.pipeline.alpha_slabs), each its
  own pinhole image gathered by its CoC discs (dofsplat.reference.alpha.slab_blur);
- ``global``: the fast method before the slabs, every CoC-widened splat composited "over" in
  one global depth order (the renderer with ALPHA_SHARP_FOOTPRINTS set to infinity here, so that
  every splat counts as sharp: one run, one draw);
- ``postfilter``: the pinhole alpha image blurred;

with ``--cut-phases``, the slabs with every cut moved by a quarter, a half and three quarters of
a slab (``phase_0.25`` ...; the same slab depth, dofsplat.pipeline.alpha_slabs's ``cut_phase``)
and ``phases_mean``, the mean of the four images (0 included): how much of the error is where
the cuts fall (a surface crossing a cut is two slabs composited "over" each other), and what
spreading the seams over the depth would give (soft slabs, unbuilt);

and with ``--study``, in NumPy on the twin's fragments (keep the size small: 160x120 takes
minutes), two rules that were measured and not kept:

- ``colour_only``: the slabs with the veils' coverage 1 - prod(1 - alpha) and only the colour
  normalised (sum alpha c / sum alpha): no coverage weights;
- ``visibility``: no slabs; each splat's blurred alpha weighted by its visibility in the
  pinhole view (the alpha-weighted mean transmittance in front of its pinhole fragments), all
  of them summed order-free: colour sum t alpha c / sum t alpha, coverage min(sum t alpha, 1).

Last, the flat-Gaussian capture of a checkered plane against the same plane as surfels in
"surface" mode, pinhole (tests/test_alpha.py's case), and the same with one colour.

    python tools/alpha_blur_variants.py [--size 320x240] [--study] [--cut-phases]
"""

import argparse
import dataclasses
import functools
import math
import sys
from pathlib import Path

import numpy as np

import dofsplat.gl.renderer
import dofsplat.pipeline
from dofsplat.bench.common import aperture_for_coc, log
from dofsplat.bench.metrics import psnr
from dofsplat.constants import ALPHA_MAX
from dofsplat.pipeline import alpha_slabs, method_views
from dofsplat.reference.passes import Fragments, rasterize
from dofsplat.reference.render import alpha_order, alpha_screen_splats
from dofsplat.scene import Scene
from dofsplat.screen_splats import ScreenSplats
from dofsplat.splats import SplatSet, scene_splats
from dofsplat.view import View

REPO = Path(__file__).resolve().parents[1]
SCENES = ("capture_3dgs", "capture_2dgs", "capture_splat")
COCS_PX = (8.0, 32.0)
ACCUM_SAMPLES = 256
#: The cut offsets (in slabs) of --cut-phases besides the renderer's own 0.
CUT_PHASES = (0.25, 0.5, 0.75)
#: The occlusion band: where the blurred card alone (accum) covers this much of a pixel, the
#: wall behind it must show through (as in tools/bench_captures.py).
BAND_COVERAGE = (0.05, 0.95)


def _alpha(frags: Fragments, screen: ScreenSplats) -> np.ndarray:
    return np.minimum(frags.weight * screen.opacity[frags.splat], ALPHA_MAX)


def _over(pixel: np.ndarray, alpha: np.ndarray, color: np.ndarray, n: int,
          background: np.ndarray) -> np.ndarray:
    """Front-to-back "over" of entries ordered per pixel: (n, 4) RGB and coverage."""
    log_keep = np.log1p(-alpha)
    running = np.cumsum(log_keep)
    first = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]])
    start = np.repeat(running[first] - log_keep[first], np.diff(np.r_[first, len(pixel)]))
    weight = np.exp(running - log_keep - start) * alpha
    rgb = np.stack([np.bincount(pixel, weight * color[:, c], minlength=n) for c in range(3)], 1)
    coverage = 1.0 - np.exp(np.bincount(pixel, log_keep, minlength=n))
    return np.concatenate([rgb + (1.0 - coverage)[:, None] * background, coverage[:, None]], 1)


def _image(flat: np.ndarray, view: View) -> np.ndarray:
    return np.flipud(flat.reshape(view.height, view.width, 4))


def colour_only_image(splat_set: SplatSet, frags: Fragments, screen: ScreenSplats, view: View,
                      background: np.ndarray) -> np.ndarray:
    """The renderer's slabs, each with the veils' coverage and only its colour normalised."""
    order = alpha_order(splat_set, view)
    slab = alpha_slabs(splat_set, order, view).slab_of(len(order))
    sequence = np.argsort(frags.pixel, kind="stable")
    pixel, row = frags.pixel[sequence], frags.splat[sequence]
    alpha, group_slab = _alpha(frags, screen)[sequence], slab[row]
    opens = np.r_[True, (pixel[1:] != pixel[:-1]) | (group_slab[1:] != group_slab[:-1])]
    opens |= group_slab < 0
    entry = np.cumsum(opens) - 1
    count = int(entry[-1]) + 1
    total = np.bincount(entry, alpha, minlength=count)
    color = np.stack([np.bincount(entry, alpha * screen.color[row, c], minlength=count)
                      for c in range(3)], 1) / np.maximum(total, 1e-30)[:, None]
    coverage = -np.expm1(np.bincount(entry, np.log1p(-alpha), minlength=count))
    return _image(_over(pixel[opens], np.minimum(coverage, ALPHA_MAX), color,
                        view.width * view.height, background), view)


def pinhole_visibility(splat_set: SplatSet, view: View) -> np.ndarray:
    """Per splat of the view's draw order: the alpha-weighted mean transmittance in front of
    its fragments in the pinhole view."""
    pinhole = dataclasses.replace(view, coc_per_inverse_depth=0.0)
    screen = alpha_screen_splats(splat_set, pinhole)
    frags = rasterize(screen, pinhole)
    sequence = np.argsort(frags.pixel, kind="stable")
    pixel, splat = frags.pixel[sequence], frags.splat[sequence]
    alpha = _alpha(frags, screen)[sequence]
    log_keep = np.log1p(-alpha)
    running = np.cumsum(log_keep)
    first = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]])
    start = np.repeat(running[first] - log_keep[first], np.diff(np.r_[first, len(pixel)]))
    transmittance = np.exp(running - log_keep - start)
    n = len(screen.opacity)
    return (np.bincount(splat, transmittance * alpha, minlength=n)
            / np.maximum(np.bincount(splat, alpha, minlength=n), 1e-30))


def visibility_image(splat_set: SplatSet, frags: Fragments, screen: ScreenSplats, view: View,
                     background: np.ndarray) -> np.ndarray:
    n = view.width * view.height
    weight = _alpha(frags, screen) * pinhole_visibility(splat_set, view)[frags.splat]
    total = np.bincount(frags.pixel, weight, minlength=n)
    coverage = np.minimum(total, 1.0)
    rgb = np.stack([np.bincount(frags.pixel, weight * screen.color[frags.splat, c], minlength=n)
                    for c in range(3)], 1) / np.maximum(total, 1e-30)[:, None]
    flat = np.concatenate([rgb * coverage[:, None] + (1.0 - coverage)[:, None] * background,
                           coverage[:, None]], 1)
    return _image(flat, view)


def global_order_render(renderer, scene: Scene) -> np.ndarray:
    """The fast method before the slabs: every splat sharp, so one run in one global order."""
    kept = dofsplat.pipeline.ALPHA_SHARP_FOOTPRINTS
    dofsplat.pipeline.ALPHA_SHARP_FOOTPRINTS = math.inf
    try:
        return renderer.render(scene, method="splat")
    finally:
        dofsplat.pipeline.ALPHA_SHARP_FOOTPRINTS = kept


def cut_phase_render(renderer, scene: Scene, phase: float) -> np.ndarray:
    """The fast method with every slab cut moved by ``phase`` slabs."""
    kept = dofsplat.gl.renderer.alpha_slabs
    dofsplat.gl.renderer.alpha_slabs = functools.partial(alpha_slabs, cut_phase=phase)
    try:
        return renderer.render(scene, method="splat")
    finally:
        dofsplat.gl.renderer.alpha_slabs = kept


def measure(renderer, scene: Scene, label: str, study: bool, cut_phases: bool,
            band: np.ndarray | None = None) -> dict:
    """The PSNRs of the images against accum, over the image (and over ``band``)."""
    accum = renderer.render(scene, method="accum", samples=ACCUM_SAMPLES)
    row = {"scene": label, "max_coc_px": float(renderer.stats["max_coc_px"])}
    images = {"splat": renderer.render(scene, method="splat")}
    images["global"] = global_order_render(renderer, scene)
    images["postfilter"] = renderer.render(scene, method="postfilter")
    if cut_phases:
        shifted = {f"phase_{p:g}": cut_phase_render(renderer, scene, p) for p in CUT_PHASES}
        images.update(shifted)
        images["phases_mean"] = np.mean([images["splat"], *shifted.values()], axis=0)
    if study:
        splat_set = scene_splats(scene)
        view = method_views(scene, splat_set.anchor, "splat", 1)[0]
        screen = alpha_screen_splats(splat_set, view)
        frags = rasterize(screen, view)
        background = np.asarray(scene.render.background, np.float64)
        images["colour_only"] = colour_only_image(splat_set, frags, screen, view, background)
        images["visibility"] = visibility_image(splat_set, frags, screen, view, background)
    for key, image in images.items():
        row[key] = psnr(image, accum)
        if band is not None:
            row[f"{key}_band"] = psnr(image[band], accum[band])
    text = ", ".join(f"{k} {row[k]:.2f}" + (f" (band {row[k + '_band']:.2f})" if band is not None
                                            else "") for k in images)
    log(f"{label} (CoC up to {row['max_coc_px']:.1f} px): {text} dB")
    return row


def flat_plane(renderer, size: tuple[int, int]) -> None:
    """tests/test_alpha.py's flat-Gaussian plane against the surfel plane (pinhole)."""
    from dofsplat.captures.samples import flat_capture
    from dofsplat.scene import Model
    from dofsplat.scene.camera import Camera
    from dofsplat.surfels import shapes

    camera = Camera(position=(0.0, 1.4, 0.9), look_at=(0.0, 0.0, 0.0), fov_y=40.0,
                    width=size[0], height=size[1])
    for pattern in ({"pattern": "checker", "color2": (0.2, 0.4, 0.8), "pattern_scale": 0.2}, {}):
        plane = shapes.make_shape("plane", size=(1.6, 1.2), spacing=0.02,
                                  color=(0.8, 0.3, 0.2), **pattern)
        surface = renderer.render(Scene(camera=camera, models=[Model("plane", plane)]))
        alpha = renderer.render(Scene(camera=camera,
                                      models=[Model("plane", None, capture=flat_capture(plane))]))
        inside = surface[..., 3] > 0.999
        log(f"flat Gaussians vs surfels, {'checker' if pattern else 'one colour'} plane "
            f"{size[0]}x{size[1]}: {psnr(alpha, surface):.2f} dB, inside the plane "
            f"{psnr(alpha[inside], surface[inside]):.2f} dB")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="320x240", help="image size (WxH)")
    parser.add_argument("--study", action="store_true",
                        help="also the NumPy rules not kept (slow: use 160x120)")
    parser.add_argument("--cut-phases", action="store_true",
                        help="also the slabs with their cuts moved, and the mean of those images")
    args = parser.parse_args()
    from dofsplat.captures.samples import flat_capture
    from dofsplat.gl.renderer import Renderer
    from dofsplat.scene.config import apply_overrides, load_scene

    width, height = (int(v) for v in args.size.split("x"))
    renderer = Renderer()
    for name in SCENES:
        base = apply_overrides(load_scene(REPO / "scenes" / f"{name}.toml"), width=width,
                               height=height)
        for coc in COCS_PX:
            measure(renderer, apply_overrides(base, aperture_radius=aperture_for_coc(base, coc)),
                    f"{name} {coc:g} px", args.study, args.cut_phases)
    surfels = apply_overrides(load_scene(REPO / "scenes" / "partial_occlusion.toml"),
                              width=width, height=height)
    occlusion = dataclasses.replace(surfels, models=[
        dataclasses.replace(m, surfels=None, capture=flat_capture(m.surfels))
        for m in surfels.models])
    card = dataclasses.replace(occlusion,
                               models=[m for m in occlusion.models if m.name == "card"])
    coverage = renderer.render(card, method="accum", samples=ACCUM_SAMPLES)[..., 3]
    band = (coverage > BAND_COVERAGE[0]) & (coverage < BAND_COVERAGE[1])
    measure(renderer, occlusion, "partial_occlusion (flat-Gaussian captures)", args.study,
            args.cut_phases, band)
    flat_plane(renderer, (96, 72))
    return 0


if __name__ == "__main__":
    sys.exit(main())
