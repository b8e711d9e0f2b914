"""Score the splat renderer against an independent ground truth: the NumPy thin-lens ray trace
of the scene's analytic shapes (dofsplat.bench.raytrace). For each scene and lens setting it
renders the truth, the fast method ("splat"), "accum" (``samples`` sheared pinhole splat
renders, without LOD) and "postfilter", and prints the PSNR of each against the truth, accum's
against fast, the truth's own noise floor (an about-lower bound from its per-pixel sample
variance) and the times.

    python tools/raytrace_truth.py [SCENE.toml ...] [--width 160] [--coc 2 8 32]
        [--lens-samples 256] [--pixel-samples 4] [--accum-samples 256] [--save DIR]

Without ``--coc`` each scene renders with its own lens; ``--coc R ...`` sets the aperture that
gives the scene a largest CoC radius of R px (dofsplat.bench.common.aperture_for_coc), one row
each (``own`` among them keeps the scene's lens). The height follows the camera's aspect. A
scene with a model the tracer cannot trace (a file, a capture, opacity < 1) is skipped with the
reason (``--drop-translucent``: with its translucent models removed, for every method, instead).
A pinhole setting (CoC 0) traces lens x pixel samples pixel positions, the same rays
a pixel as a blurred one. ``--save DIR`` writes each image as
``DIR/<scene>-<setting>-<method>.npy``.
"""

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from dofsplat.bench.common import aperture_for_coc
from dofsplat.bench.metrics import psnr
from dofsplat.bench.raytrace import raytrace_with_noise, untraceable_reason
from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.scene.config import apply_overrides, load_scene


def settings(scene: Scene, cocs: list[str]) -> list[tuple[str, Scene]]:
    """(label, scene) per lens setting: "own" or a largest CoC radius in px."""
    out = []
    for coc in cocs or ["own"]:
        if coc == "own":
            out.append((f"own (a={scene.lens.aperture_radius:g})", scene))
        else:
            aperture = aperture_for_coc(scene, float(coc))
            out.append((f"CoC {float(coc):g} px", apply_overrides(scene, aperture_radius=aperture)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes", nargs="*", default=["scenes/default.toml"])
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--coc", nargs="+", default=[], metavar="PX",
                        help="largest CoC radii (px) to set, or 'own' for the scene's lens")
    parser.add_argument("--lens-samples", type=int, default=256)
    parser.add_argument("--pixel-samples", type=int, default=4)
    parser.add_argument("--accum-samples", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save", type=Path, default=None)
    parser.add_argument("--drop-translucent", action="store_true",
                        help="remove models with opacity < 1 from the scene (for every method) "
                             "instead of skipping it")
    args = parser.parse_args()
    renderer = Renderer()
    print(f"truth: {args.lens_samples} lens x {args.pixel_samples} pixel samples a pixel; "
          f"accum: {args.accum_samples} lens samples, lod off; GL: {renderer.gl_renderer}")
    header = (f"{'scene':<16} {'setting':<18} {'maxCoC':>6} {'fast':>7} {'accum':>7} "
              f"{'postf':>7} {'acc/fast':>8} {'floor':>7} {'trace s':>8} {'accum s':>8}")
    print(header)
    for path in args.scenes:
        loaded = load_scene(path)
        cam = loaded.camera
        height = max(1, round(args.width * cam.height / cam.width))
        scene = apply_overrides(loaded, width=args.width, height=height)
        if args.drop_translucent:
            dropped = [m.name for m in scene.models if m.opacity < 1.0]
            scene = dataclasses.replace(scene, models=[m for m in scene.models
                                                       if m.opacity >= 1.0])
            if dropped:
                print(f"{Path(path).stem}: dropped {len(dropped)} translucent models "
                      f"({', '.join(dropped)})")
        why = untraceable_reason(scene)
        if why:
            print(f"{Path(path).stem:<16} skipped: {why}")
            continue
        for label, s in settings(scene, args.coc):
            start = time.perf_counter()
            # A pinhole has one lens point: spend the same rays on pixel positions instead.
            pixel_samples = args.pixel_samples * (args.lens_samples if s.lens.is_pinhole else 1)
            truth, noise = raytrace_with_noise(s, args.lens_samples, pixel_samples, args.seed)
            trace_s = time.perf_counter() - start
            fast = renderer.render(s)
            max_coc = float(renderer.stats["max_coc_px"])
            start = time.perf_counter()
            accum = renderer.render(apply_overrides(s, method="accum", samples=args.accum_samples,
                                                    lod=False))
            accum_s = time.perf_counter() - start
            post = renderer.render(apply_overrides(s, method="postfilter"))
            floor = 10.0 * math.log10(1.0 / max(float(noise.mean()), 1e-20))
            print(f"{Path(path).stem:<16} {label:<18} {max_coc:6.1f} {psnr(fast, truth):7.2f} "
                  f"{psnr(accum, truth):7.2f} {psnr(post, truth):7.2f} "
                  f"{psnr(accum, fast):8.2f} {floor:7.1f} {trace_s:8.1f} {accum_s:8.1f}",
                  flush=True)
            if args.save:
                args.save.mkdir(parents=True, exist_ok=True)
                tag = f"{Path(path).stem}-{label.split(' (')[0].replace(' ', '')}"
                for name, image in (("truth", truth), ("fast", fast), ("accum", accum),
                                    ("postfilter", post)):
                    np.save(args.save / f"{tag}-{name}.npy", image)
    return 0


if __name__ == "__main__":
    sys.exit(main())
