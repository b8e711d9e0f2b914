"""Measure a rule for the light of hidden surfaces under strong blur (issue 12; docs/performance.md,
"Half the strong-blur error is light from hidden surfaces"), in NumPy on the reference twin.

The fast method peels the splats that the pinhole view hides behind a nearer surface into its
later layers, and composites their blurred light under the nearer one's blurred fringe. Where both
lie on the same side of the focus plane and the hidden one is blurred more (the default scene's
floor behind its box), the rays that would carry that light to a pixel beyond the fringe are the
ones the nearer surface stops, so ``accum`` has almost none of it. The rule studied here scales
such a splat's kernel amplitude by its visibility from the lens: one minus the mean, over a disc
of radius |rho_F - rho_b| around its centre (rho: signed CoC radius, px; F: the nearer surface
at the centre in the pinhole view), of the pinhole coverage of whatever lies nearer than it
there. A hidden splat that the lens can see around the edge keeps part of its weight; one deep
behind keeps none. Splats in focus, or hidden behind a surface on the other side of the focus
(a blurred card in front of a sharp wall), keep their weight: there "over" is already right.

For each CoC radius it prints the PSNR against ``accum`` (256 lens samples, on the GPU) of the
reference image as built and with the rule (the first layer of a pinhole reference view gives
the coverage and depth, sampled at ``--taps`` points of the disc, nearest pixel):

    python tools/hidden_light_study.py [--size 80x60] [--coc 8 16 32 64] [--taps 32]

Measured (llvmpipe accum, default scene, LOD on as in ``bench lod``), 8 / 16 / 32 / 64 px:
160x120 (``bench lod``'s size) 39.38 -> 38.74, 36.32 -> 36.84, 32.62 -> 34.03, 30.87 -> 32.27 dB;
80x60 36.53 -> 37.00, 32.57 -> 34.00, 30.91 -> 32.42, 32.99 -> 32.95 dB. The rule on every
hidden splat instead (also in focus or across the focus): 29.48 dB at 32 px, 80x60. Not built
into the renderer: it needs a pinhole coverage pass per blurred view before the setup stage.
"""

import argparse
import dataclasses
import sys

import numpy as np

import dofsplat.reference.render as reference_render
from dofsplat.bench.common import aperture_for_coc, log
from dofsplat.bench.metrics import psnr
from dofsplat.bench.scenes import default_scene
from dofsplat.reference.render import render_reference, render_view
from dofsplat.scene import Scene
from dofsplat.screen_splats import ScreenSplats
from dofsplat.splats import SplatSet
from dofsplat.view import View

#: A splat is hidden when the pinhole view's first surface at its centre is nearer than its
#: own depth by more than this fraction of it (and the taps count what is nearer by as much).
HIDDEN_DEPTH_FRACTION = 0.05


def disc_taps(count: int) -> np.ndarray:
    """(count, 2) points spread evenly over the unit disc (a Fibonacci spiral)."""
    k = np.arange(count) + 0.5
    radius, angle = np.sqrt(k / count), k * 2.399963229728653
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def lens_visibility(screen: ScreenSplats, view: View, coverage: np.ndarray, depth: np.ndarray,
                    taps: np.ndarray) -> np.ndarray:
    """(N,) the weight of each splat under the rule (1 where it does not apply). ``coverage``
    and ``depth``: the pinhole view's first layer (GL orientation, as the splats' centres)."""
    height, width = coverage.shape
    centre, z = screen.center_px, screen.view_depth

    def signed_coc(zz: np.ndarray) -> np.ndarray:
        return view.coc_per_inverse_depth * (1.0 / zz - view.inverse_focus)

    def at(x: np.ndarray, y: np.ndarray, field: np.ndarray) -> np.ndarray:
        return field[np.clip(y.astype(int), 0, height - 1), np.clip(x.astype(int), 0, width - 1)]

    front = at(centre[:, 0], centre[:, 1], depth)
    limit = z * (1.0 - HIDDEN_DEPTH_FRACTION)
    hidden = np.isfinite(front) & (front < limit)
    rho_b = signed_coc(z)
    rho_f = signed_coc(np.where(hidden, front, 1.0))
    applies = hidden & (np.sign(rho_f) == np.sign(rho_b)) & (np.abs(rho_b) > np.abs(rho_f))
    index = np.flatnonzero(applies)
    radius = np.abs(rho_f - rho_b)[index]
    blocked = np.zeros(len(index))
    for tap in taps:
        x = centre[index, 0] + radius * tap[0]
        y = centre[index, 1] + radius * tap[1]
        blocked += at(x, y, coverage) * (at(x, y, depth) < limit[index])
    weight = np.ones(len(z))
    weight[index] = 1.0 - blocked / len(taps)
    return weight


def with_rule(scene: Scene, taps: np.ndarray):
    """A stand-in for the reference's setup stage of ``scene`` that applies the rule to its
    blurred views (its pinhole reference view goes through it unchanged)."""
    plain = reference_render.screen_splats

    def screen_splats(splat_set: SplatSet, view: View) -> ScreenSplats:
        screen = plain(splat_set, view)
        if view.coc_per_inverse_depth == 0.0:
            return screen
        first = render_view(scene, splat_set, dataclasses.replace(view, coc_per_inverse_depth=0.0))
        sums = first.depth_opacity_ranges[0]
        depth = np.where(sums[..., 3] > 0, sums[..., 0] / np.maximum(sums[..., 3], 1e-30),
                         np.inf)
        coverage = np.clip(first.color_weights[0][..., 3], 0.0, 1.0)
        screen.amplitude *= lens_visibility(screen, view, coverage, depth, taps)
        return screen

    return screen_splats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="80x60", help="image size (WxH)")
    parser.add_argument("--coc", type=float, nargs="+", default=[8.0, 16.0, 32.0, 64.0],
                        help="largest CoC radii (px)")
    parser.add_argument("--taps", type=int, default=32, help="samples of the disc per splat")
    args = parser.parse_args()
    from dofsplat.gl.renderer import Renderer

    width, height = (int(v) for v in args.size.split("x"))
    base = default_scene(width, height).scene
    renderer = Renderer()
    taps = disc_taps(args.taps)
    plain = reference_render.screen_splats
    for coc in args.coc:
        lens = dataclasses.replace(base.lens, aperture_radius=aperture_for_coc(base, coc))
        scene = dataclasses.replace(base, lens=lens)
        truth = renderer.render(scene, method="accum", samples=256)
        built = render_reference(scene)
        reference_render.screen_splats = with_rule(scene, taps)
        try:
            ruled = render_reference(scene)
        finally:
            reference_render.screen_splats = plain
        log(f"default scene {width}x{height}, CoC {coc:g} px: as built "
            f"{psnr(built[..., :3], truth[..., :3]):.2f} dB, with the rule "
            f"{psnr(ruled[..., :3], truth[..., :3]):.2f} dB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
