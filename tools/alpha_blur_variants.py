"""Measure candidate rules for compositing CoC-blurred capture splats (issue 15, item "the fast
method beats postfilter"; docs/captures.md, "What the fast method gets wrong").

On each sample capture scene at a largest CoC radius of 8 and 32 px (the aperture solved as in
tools/bench_captures.py), and on scenes/partial_occlusion.toml with both planes as flat-Gaussian
captures (its own lens, CoC up to ~17.6 px at 320 px wide, scaled with the size; also over the
band where the card's blurred edge lies over the wall), it prints the PSNR against "accum" with
256 lens samples (GPU) of:

- ``splat``: the fast method as built (GPU): every CoC-widened splat composited "over" in one
  global depth order;
- ``postfilter`` (GPU): the pinhole alpha image blurred;
- ``slabs``: the same blurred fragments (NumPy twin's setup and rasteriser), the sorted list cut
  greedily into depth slabs (a new slab where a splat lies deeper than the slab's first splat
  plus SLAB_COCS of its own CoC radius in scene units, and for each splat without blur, so
  that sharp splats keep the exact "over"); per pixel and slab the colour is the
  normalised sum of alpha c / sum of alpha and the coverage 1 - prod(1 - alpha), slabs
  composited front to back. The coverage is that of ``splat``; only the colour weights change;
- ``visibility``: each splat's blurred alpha weighted by its visibility in the pinhole view
  (the mean transmittance in front of it over its own pinhole fragments, weighted by their
  alpha), composited order-free: colour sum t alpha c / sum t alpha, coverage
  min(sum t alpha, 1).

A study, not a renderer: the variants run in NumPy on the twin's fragments, so keep the size
small (160x120 takes a minute).

    python tools/alpha_blur_variants.py [--size 160x120]
"""

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from dofsplat.bench.common import aperture_for_coc, log
from dofsplat.bench.metrics import psnr
from dofsplat.constants import ALPHA_MAX
from dofsplat.pipeline import method_views
from dofsplat.reference.passes import Fragments, rasterize
from dofsplat.reference.render import alpha_screen_splats
from dofsplat.scene import Scene
from dofsplat.screen_splats import ScreenSplats
from dofsplat.splats import scene_splats
from dofsplat.view import View

REPO = Path(__file__).resolve().parents[1]
SCENES = ("capture_3dgs", "capture_2dgs", "capture_splat")
COCS_PX = (8.0, 32.0)
ACCUM_SAMPLES = 256
#: Depth thickness of a slab in CoC radii (scene units) of the splat that would extend it.
SLAB_COCS = 4.0
#: The occlusion band: where the blurred card alone (accum) covers this much of a pixel, the
#: wall behind it must show through (as in tools/bench_captures.py).
BAND_COVERAGE = (0.05, 0.95)


def _by_pixel(frags: Fragments) -> np.ndarray:
    """Fragment order per pixel, draw order (= depth order) kept within a pixel."""
    return np.argsort(frags.pixel, kind="stable")


def _composite(pixel: np.ndarray, alpha: np.ndarray, color: np.ndarray, n: int,
               background: np.ndarray) -> np.ndarray:
    """Front-to-back "over" of entries already ordered per pixel: (n, 4) RGB and coverage."""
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


def _alpha(frags: Fragments, screen: ScreenSplats) -> np.ndarray:
    return np.minimum(frags.weight * screen.opacity[frags.splat], ALPHA_MAX)


def slab_ids(screen: ScreenSplats, view: View) -> np.ndarray:
    """Per splat (rows nearest first) its depth slab: greedy, a new slab where a splat lies
    beyond the slab's first depth plus SLAB_COCS of its CoC radius in scene units; a splat
    without blur is a slab of its own (the pinhole's exact "over")."""
    depth = screen.view_depth
    reach = SLAB_COCS * screen.coc_radius_px * depth / view.eta
    ids = np.zeros(len(depth), np.int64)
    slab, front = 0, depth[0] if len(depth) else 0.0
    for i in range(len(depth)):
        if depth[i] > front + reach[i] or reach[i] <= 0.0:
            slab, front = slab + 1, depth[i]
        ids[i] = slab
    return ids


def slabs_image(frags: Fragments, screen: ScreenSplats, view: View,
                background: np.ndarray) -> np.ndarray:
    order = _by_pixel(frags)
    pixel, splat = frags.pixel[order], frags.splat[order]
    alpha = _alpha(frags, screen)[order]
    slab = slab_ids(screen, view)[splat]
    starts = np.r_[True, (pixel[1:] != pixel[:-1]) | (slab[1:] != slab[:-1])]
    group = np.cumsum(starts) - 1
    count = int(group[-1]) + 1 if len(group) else 0
    weight = np.bincount(group, alpha, minlength=count)
    color = np.stack([np.bincount(group, alpha * screen.color[splat, c], minlength=count)
                      for c in range(3)], 1) / np.maximum(weight, 1e-30)[:, None]
    coverage = 1.0 - np.exp(np.bincount(group, np.log1p(-alpha), minlength=count))
    flat = _composite(pixel[starts], np.minimum(coverage, ALPHA_MAX), color,
                      view.width * view.height, background)
    return _image(flat, view)


def pinhole_visibility(splat_set, view: View, slabs: np.ndarray | None = None) -> np.ndarray:
    """Per splat of the view's draw order: the alpha-weighted mean transmittance in front of
    its fragments in the pinhole view (with ``slabs``, per splat: of the splats in its own
    slab only)."""
    pinhole = dataclasses.replace(view, coc_per_inverse_depth=0.0)
    screen = alpha_screen_splats(splat_set, pinhole)
    frags = rasterize(screen, pinhole)
    order = _by_pixel(frags)
    pixel, splat, alpha = frags.pixel[order], frags.splat[order], _alpha(frags, screen)[order]
    group = pixel if slabs is None else pixel * (int(slabs.max()) + 1) + slabs[splat]
    log_keep = np.log1p(-alpha)
    running = np.cumsum(log_keep)
    first = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    start = np.repeat(running[first] - log_keep[first], np.diff(np.r_[first, len(pixel)]))
    transmittance = np.exp(running - log_keep - start)
    n = len(screen.opacity)
    return (np.bincount(splat, transmittance * alpha, minlength=n)
            / np.maximum(np.bincount(splat, alpha, minlength=n), 1e-30))


def slab_visibility_image(frags: Fragments, screen: ScreenSplats, view: View,
                          background: np.ndarray, visibility: np.ndarray) -> np.ndarray:
    """Per pixel and slab, colour sum t alpha c / sum t alpha and coverage min(sum t alpha, 1)
    (t: the visibility within the splat's slab), slabs composited front to back."""
    order = _by_pixel(frags)
    pixel, splat = frags.pixel[order], frags.splat[order]
    weight = _alpha(frags, screen)[order] * visibility[splat]
    slab = slab_ids(screen, view)[splat]
    starts = np.r_[True, (pixel[1:] != pixel[:-1]) | (slab[1:] != slab[:-1])]
    group = np.cumsum(starts) - 1
    count = int(group[-1]) + 1 if len(group) else 0
    total = np.bincount(group, weight, minlength=count)
    color = np.stack([np.bincount(group, weight * screen.color[splat, c], minlength=count)
                      for c in range(3)], 1) / np.maximum(total, 1e-30)[:, None]
    flat = _composite(pixel[starts], np.minimum(total, ALPHA_MAX), color,
                      view.width * view.height, background)
    return _image(flat, view)


def visibility_image(frags: Fragments, screen: ScreenSplats, view: View, background: np.ndarray,
                     visibility: np.ndarray) -> np.ndarray:
    n = view.width * view.height
    weight = _alpha(frags, screen) * visibility[frags.splat]
    total = np.bincount(frags.pixel, weight, minlength=n)
    coverage = np.minimum(total, 1.0)
    rgb = np.stack([np.bincount(frags.pixel, weight * screen.color[frags.splat, c], minlength=n)
                    for c in range(3)], 1) / np.maximum(total, 1e-30)[:, None]
    flat = np.concatenate([rgb * coverage[:, None] + (1.0 - coverage)[:, None] * background,
                           coverage[:, None]], 1)
    return _image(flat, view)


def measure(renderer, scene: Scene, label: str, band: np.ndarray | None = None) -> dict:
    """The PSNRs of the four images against accum, over the image (and over ``band``)."""
    accum = renderer.render(scene, method="accum", samples=ACCUM_SAMPLES)
    row = {"scene": label, "max_coc_px": float(renderer.stats["max_coc_px"])}
    images = {method: renderer.render(scene, method=method) for method in ("splat", "postfilter")}
    splat_set = scene_splats(scene)
    view = method_views(scene, splat_set.anchor, "splat", 1)[0]
    screen = alpha_screen_splats(splat_set, view)
    frags = rasterize(screen, view)
    background = np.asarray(scene.render.background, np.float64)
    images["slabs"] = slabs_image(frags, screen, view, background)
    images["visibility"] = visibility_image(frags, screen, view, background,
                                            pinhole_visibility(splat_set, view))
    images["slab_visibility"] = slab_visibility_image(
        frags, screen, view, background,
        pinhole_visibility(splat_set, view, slab_ids(screen, view)))
    for key, image in images.items():
        row[key] = psnr(image, accum)
        if band is not None:
            row[f"{key}_band"] = psnr(image[band], accum[band])
    text = ", ".join(f"{k} {row[k]:.2f}" + (f" (band {row[k + '_band']:.2f})" if band is not None
                                            else "") for k in images)
    log(f"{label} (CoC up to {row['max_coc_px']:.1f} px): {text} dB")
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="160x120", help="image size (WxH)")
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
                    f"{name} {coc:g} px")
    surfels = apply_overrides(load_scene(REPO / "scenes" / "partial_occlusion.toml"),
                              width=width, height=height)
    occlusion = dataclasses.replace(surfels, models=[
        dataclasses.replace(m, surfels=None, capture=flat_capture(m.surfels))
        for m in surfels.models])
    card = dataclasses.replace(occlusion, models=[m for m in occlusion.models if m.name == "card"])
    coverage = renderer.render(card, method="accum", samples=ACCUM_SAMPLES)[..., 3]
    band = (coverage > BAND_COVERAGE[0]) & (coverage < BAND_COVERAGE[1])
    measure(renderer, occlusion, "partial_occlusion (flat-Gaussian captures)", band)
    return 0


if __name__ == "__main__":
    sys.exit(main())
