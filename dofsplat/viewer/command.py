"""``dofsplat view``: the viewer run from the command line (interactive, or a fixed number of
frames and a screenshot)."""

import argparse
import time
from pathlib import Path

from dofsplat.errors import DofsplatError
from dofsplat.image_io import check_output_path
from dofsplat.scene.flags import load_with_overrides, scene_overrides
from dofsplat.scene.loading import DEFAULT_SCENE_PATH
from dofsplat.scene.overrides import apply_overrides
from dofsplat.viewer.app import Viewer
from dofsplat.viewer.display import write_window_image
from dofsplat.viewer.keyframes import is_batch_spec, load_keyframes
from dofsplat.viewer.overlays import COMPARISONS
from dofsplat.viewer.window import check_display, import_ui


def run_viewer(args: argparse.Namespace) -> int:
    """``dofsplat view``: the interactive window, or with ``--frames`` N frames, the window
    saved to ``--screenshot``, exit 0. SCENE may be a batch spec: its keyframes are loaded and
    the first one shown."""
    start = time.perf_counter()
    if args.frames is not None and args.frames < 1:
        raise DofsplatError(f"--frames must be >= 1 (got {args.frames})")
    if args.screenshot is not None:
        if args.frames is None:
            raise DofsplatError("--screenshot needs --frames N (the frame to save)")
        check_output_path(args.screenshot)
    check_display()
    import_ui()
    keyframes = []
    if args.scene and is_batch_spec(args.scene):
        source, keyframes = load_keyframes(args.scene)
        scene = apply_overrides(keyframes[0], **scene_overrides(args))
    else:
        source, scene = Path(args.scene or DEFAULT_SCENE_PATH), load_with_overrides(args)
    viewer = Viewer(scene, source=source, vsync=not args.no_vsync and args.frames is None,
                    save_prefix=args.save_prefix)
    viewer.set_keyframes(keyframes)
    viewer.set_overlay(args.overlay)
    if args.compare is not None:
        viewer.set_compare(True)
        viewer.heat_map = args.compare == COMPARISONS[1]
    frames = args.frames
    try:
        pixels = viewer.step(capture=frames == 1)
        startup_s = time.perf_counter() - start
        if frames is None:
            viewer.run()
            return 0
        if frames > 1:
            pixels = viewer.run(frames - 1)
        if pixels is None:
            raise DofsplatError("the window was closed before the last frame")
        if args.screenshot is not None:
            write_window_image(args.screenshot, pixels)
        saved = f"wrote {args.screenshot}: " if args.screenshot else ""
        compared = viewer.frames.psnr
        psnr = (f", PSNR fast vs accum ({viewer.accum_count}/{viewer.accum_total} samples) "
                f"{compared:.2f} dB" if compared is not None else "")
        print(f"{saved}{frames} frames, window {pixels.shape[1]}x{pixels.shape[0]}, "
              f"start-up {startup_s:.2f} s, last render {viewer.stats.get('frame_ms', 0):.1f} ms, "
              f"last frame {viewer.frame_ms:.1f} ms{psnr}, {viewer.renderer.gl_renderer}")
    finally:
        viewer.close()
    return 0
