"""The viewer's interaction figures (issue 16): a scripted drag through the viewer's own input
handlers, in a real window, timing every frame, then the time until the full image is back.

    xvfb-run -a python tools/viewer_drag.py [SCENE] [--width 640 --height 480] [--events 40]
                                            [--kind orbit|focus] [--overlay none|coc|peaking]
                                            [--json OUT.json]

``orbit``: a left-button drag across the image (``on_cursor_pos`` / ``on_mouse_button``), one
cursor event a frame. ``focus``: a focus pull as the panel's slider makes it (``touch`` and
``apply(focus_distance=...)`` each frame, then ``release``). Prints the median and the spread
of the interaction frames (whole frames: events, render, panel, swap), the levels chosen, and
the seconds from the last event to the full-resolution image on screen.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from dofsplat.bench.common import machine_info
from dofsplat.jsonfile import json_ready, write_json_atomic
from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene
from dofsplat.scene.overrides import apply_overrides
from dofsplat.viewer.overlays import OVERLAYS

GLFW_PRESS, GLFW_RELEASE, GLFW_LEFT = 1, 0, 0
#: Longest wait for the full image after the drag (s).
FULL_IMAGE_TIMEOUT_S = 30.0


def _drag(viewer, events: int, kind: str) -> list[dict]:
    w, h = viewer.image_size
    x0, y = viewer.panel_width_px + w * 0.3, h * 0.5
    frames = []
    focus = viewer.scene.lens.focus_distance
    if kind == "orbit":
        viewer.on_cursor_pos(None, x0, y)
        viewer.on_mouse_button(None, GLFW_LEFT, GLFW_PRESS, 0)
    for i in range(events):
        if kind == "orbit":
            viewer.on_cursor_pos(None, x0 + 6.0 * (i + 1), y + 2.0 * np.sin(i / 4))
        else:
            viewer.touch()
            viewer.apply(focus_distance=focus * (1.0 + 0.5 * np.sin(i / 6)))
        viewer.step()
        shown = viewer.frames.interaction
        frames.append({"frame_ms": viewer.frame_ms,
                       "level": None if shown is None else shown["level"],
                       "size": None if shown is None else [shown["width"], shown["height"]]})
    if kind == "orbit":
        viewer.on_mouse_button(None, GLFW_LEFT, GLFW_RELEASE, 0)
    else:
        viewer.release()  # the slider let go, as the panel reports it
    return frames


def _until_full(viewer) -> float:
    """Seconds from now (the last event) until a frame shows the full image."""
    start = time.perf_counter()
    while time.perf_counter() - start < FULL_IMAGE_TIMEOUT_S:
        viewer.step(wait=True)
        if viewer.frames.shown_is_full and viewer.image is not None:
            return time.perf_counter() - start
    raise RuntimeError("the full image did not come back")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE_PATH))
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--events", type=int, default=40)
    parser.add_argument("--kind", choices=("orbit", "focus"), default="orbit")
    parser.add_argument("--overlay", choices=OVERLAYS, default="none",
                        help="an overlay on during the drag")
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args(argv)

    from dofsplat.viewer.app import Viewer

    scene = apply_overrides(load_scene(args.scene), width=args.width, height=args.height)
    viewer = Viewer(scene, source=Path(args.scene), vsync=False)
    viewer.set_overlay(args.overlay)
    try:
        viewer.step()  # the first full image
        full_ms = float(viewer.stats["frame_ms"])
        frames = _drag(viewer, args.events, args.kind)
        settle_s = _until_full(viewer)
    finally:
        viewer.close()
    times = [f["frame_ms"] for f in frames]
    result = {
        "scene": args.scene, "image": [args.width, args.height], "kind": args.kind,
        "overlay": args.overlay,
        "events": args.events, "target_ms": viewer.frames.target_ms,
        "full_render_ms": full_ms, "median_frame_ms": statistics.median(times),
        "p90_frame_ms": float(np.percentile(times, 90)), "max_frame_ms": max(times),
        "levels": [f["level"] for f in frames], "sizes": sorted({tuple(f["size"])
                                                               for f in frames if f["size"]}),
        "full_image_after_last_event_s": settle_s, "machine": machine_info(viewer.gl_renderer),
    }
    print(f"{args.kind} drag ({args.overlay} overlay), {args.events} events, "
          f"{args.width}x{args.height}: median frame "
          f"{result['median_frame_ms']:.0f} ms (p90 {result['p90_frame_ms']:.0f}, max "
          f"{result['max_frame_ms']:.0f}), levels {sorted(set(result['levels']) - {None})}, "
          f"full image {settle_s:.2f} s after the last event (full render {full_ms:.0f} ms)")
    if args.json:
        write_json_atomic(args.json, json_ready(result, "null"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
