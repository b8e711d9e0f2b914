"""Frame times of several checkouts of dofsplat side by side, frame by frame: one worker process
per checkout (its own ``PYTHONPATH``, its own EGL context) renders the same scene, and the
workers take turns, a pinhole and a blurred frame each per round, so that a change in the
machine's load falls on every checkout alike. Prints each checkout's median frame time and the
median over rounds of the first checkout's time over each other's (> 1: faster than the first).

    python tools/ab_frames.py BEFORE_CHECKOUT AFTER_CHECKOUT [...] [--scene TOML | --dense N]
        [--width 400 --height 300] [--rounds 7]

``--dense N``: the benchmarks' default layout scaled to at least N surfels
(``dofsplat.bench.scenes.dense_scene``) instead of a scene file. Run it from a virtual
environment with dofsplat's dependencies; each checkout's own code is what its worker imports.
The frames are read back to ``ctx.finish()``; the first frame of each kind is a warm-up.
"""

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

KINDS = ("pinhole", "blurred")


def worker(scene_arg: str, dense: int, width: int, height: int) -> None:
    """Render on request: read a kind per line from stdin, print that frame's milliseconds."""
    from dofsplat.gl.renderer import Renderer
    from dofsplat.scene.overrides import apply_overrides

    if dense:
        from dofsplat.bench.scenes import dense_scene
        scene = dense_scene(dense, width, height).scene
    else:
        from dofsplat.scene.loading import load_scene
        scene = apply_overrides(load_scene(scene_arg), width=width, height=height)
    scenes = {"pinhole": apply_overrides(scene, aperture_radius=0.0), "blurred": scene}
    renderer = Renderer()
    for s in scenes.values():
        renderer.render(s)
    print("ready", flush=True)
    for line in sys.stdin:
        s = scenes[line.strip()]
        renderer.ctx.finish()
        start = time.perf_counter()
        renderer.render(s)
        renderer.ctx.finish()
        print(f"{1e3 * (time.perf_counter() - start):.3f}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkouts", nargs="+", type=Path)
    parser.add_argument("--scene", default="scenes/default.toml")
    parser.add_argument("--dense", type=int, default=0)
    parser.add_argument("--width", type=int, default=400)
    parser.add_argument("--height", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.scene, args.dense, args.width, args.height)
        return 0
    scene = str(Path(args.scene).resolve())
    procs = []
    for checkout in args.checkouts:
        env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
        command = [sys.executable, str(Path(__file__).resolve()), *map(str, args.checkouts),
                   "--worker", "--scene", scene, "--dense", str(args.dense),
                   "--width", str(args.width), "--height", str(args.height)]
        procs.append(subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, env=env))
    for p in procs:
        if p.stdout.readline().strip() != "ready":
            raise SystemExit("ab_frames: a worker did not start")
    times = {(i, kind): [] for i in range(len(procs)) for kind in KINDS}
    for _ in range(args.rounds):
        for kind in KINDS:
            for i, p in enumerate(procs):
                p.stdin.write(kind + "\n")
                p.stdin.flush()
                times[(i, kind)].append(float(p.stdout.readline()))
    for p in procs:
        p.stdin.close()
        p.wait()
    for kind in KINDS:
        first = times[(0, kind)]
        cells = []
        for i, checkout in enumerate(args.checkouts):
            own = times[(i, kind)]
            ratio = statistics.median(a / b for a, b in zip(first, own, strict=True))
            cells.append(f"{checkout}: {statistics.median(own):.0f} ms ({ratio:.2f}x)")
        print(f"{kind}: " + " | ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
