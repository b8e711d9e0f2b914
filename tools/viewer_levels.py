"""What each interaction level of the viewer costs and how close it looks (issue 16): every rung
of ``dofsplat.viewer.interaction.LEVELS`` rendered headless on a scene, its median time and
its PSNR against the full image (the reduced frame scaled up nearest-texel, as the window
shows it), beside alternatives the ladder does not use: a quarter of the size alone, the
pinhole view and a higher LOD bias alone at that size.

    python tools/viewer_levels.py [SCENE] [--width 640 --height 480] [--repeat 5] [--json OUT]

The ``nominal_cost`` of each level (its time over the full image's) is what this prints, on
llvmpipe, for the default scene.
"""

import argparse
import statistics
import sys
import time

import numpy as np

from dofsplat.bench.common import machine_info
from dofsplat.bench.metrics import psnr
from dofsplat.gl.renderer import Renderer
from dofsplat.jsonfile import json_ready, write_json_atomic
from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene
from dofsplat.scene.overrides import apply_overrides
from dofsplat.viewer.interaction import LEVELS, Level, level_scene
from dofsplat.viewer.overlays import upscaled


def _timed(renderer: Renderer, scene, repeat: int) -> tuple[np.ndarray, float]:
    view = renderer.views(scene)[0]
    image, _ = renderer.render_view(scene, view)  # warm-up: draw list, targets
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        image, _ = renderer.render_view(scene, view)
        times.append(1e3 * (time.perf_counter() - start))
    return np.array(image), statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE_PATH))
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", help="write the table to this JSON file")
    args = parser.parse_args(argv)
    scene = apply_overrides(load_scene(args.scene), width=args.width, height=args.height)
    renderer = Renderer()
    full, full_ms = _timed(renderer, level_scene(scene, LEVELS[0]), args.repeat)
    quarter = Level(0.25, None, None, None, 0.0)
    candidates = [(f"level {i}", level_scene(scene, level))
                  for i, level in enumerate(LEVELS) if i > 0]
    candidates += [
        ("1/4 size", level_scene(scene, quarter)),
        ("pinhole, 1/4 size", apply_overrides(level_scene(scene, quarter), aperture_radius=0.0)),
        ("LOD bias 1, 1/4 size", apply_overrides(level_scene(scene, quarter), lod_bias=1.0)),
    ]
    rows = [{"name": "level 0", "size": [args.width, args.height], "ms": full_ms, "cost": 1.0}]
    print(f"level 0 (the full image) {args.width}x{args.height}  {full_ms:7.1f} ms")
    for name, reduced in candidates:
        image, ms = _timed(renderer, reduced, args.repeat)
        db = psnr(upscaled(image, (args.width, args.height)), full)
        render = reduced.render
        rows.append({"name": name, "size": [reduced.camera.width, reduced.camera.height],
                     "layers": render.layers, "lod_footprint_px": render.lod_footprint_px,
                     "lod_bias": render.lod_bias,
                     "ms": ms, "cost": ms / full_ms, "psnr_db": db})
        print(f"{name:22s} {reduced.camera.width:4d}x{reduced.camera.height:<4d} layers "
              f"{render.layers or 'auto'!s:4s} footprint {render.lod_footprint_px:4.1f} px bias "
              f"{render.lod_bias:4.2f}  "
              f"{ms:7.1f} ms  cost {ms / full_ms:.3f}  PSNR {db:5.1f} dB", flush=True)
    if args.json:
        write_json_atomic(args.json, json_ready({
            "scene": args.scene, "full_ms": full_ms, "repeat": args.repeat,
            "machine": machine_info(renderer.gl_renderer), "rows": rows}, "null"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
