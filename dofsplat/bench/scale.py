"""``dofsplat bench scale``: frame time and peak memory against surfel count and resolution.

Surfel counts (10⁴ … 10⁷): the default scene's layout with every spacing scaled to reach the
count (:func:`dofsplat.bench.scenes.dense_scene`), at ``SURFEL_SWEEP_SIZE``. Resolutions (256² …
2048²): the default scene. Each point is a pinhole and a blurred frame (a largest CoC of
``BLUR_COC_FRACTION`` of the image width, so the same lens at every resolution), LOD on.

Every point runs in a fresh process, so that its peak resident memory is its own: scene
generation, the LOD hierarchy (built, with an empty cache of the process's own), uploads and
frames. With a software rasteriser the GL buffers live in that memory too. The first frame,
upload and hierarchy build included, is reported as ``setup_s``.

Writes ``scale.json`` and ``scale.png`` (``scale-quick.*`` with ``--quick``).
"""

import dataclasses
import multiprocessing
import os
import resource
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dofsplat.bench.common import (
    aperture_for_coc,
    log,
    machine_info,
    machine_line,
    pyplot,
    require_matplotlib,
    save_figure,
    save_result,
    time_frames,
)
from dofsplat.errors import DofsplatError
from dofsplat.gl.renderer import Renderer

#: The blurred frames' largest CoC radius, as a fraction of the image width.
BLUR_COC_FRACTION = 0.025
#: Image size of the surfel-count sweep.
SURFEL_SWEEP_SIZE = 512


@dataclass(frozen=True)
class ScaleBenchConfig:
    """What one run measures. ``quick()`` and ``full()`` are the command line's two modes."""

    mode: str
    surfel_counts: tuple[int, ...]
    sizes: tuple[int, ...]  # square images, pixels a side
    repeats: int
    point_budget_s: float

    @classmethod
    def quick(cls) -> "ScaleBenchConfig":
        return cls("quick", (10_000, 100_000, 1_000_000), (256, 512), repeats=2,
                   point_budget_s=2.0)

    @classmethod
    def full(cls) -> "ScaleBenchConfig":
        return cls("full", (10_000, 100_000, 1_000_000, 10_000_000), (256, 512, 1024, 2048),
                   repeats=5, point_budget_s=10.0)


# --- one point, in its own process ---------------------------------------------------------------


def measure_point(sweep: str, value: int, repeats: int, budget_s: float) -> dict[str, Any]:
    """Runs in a fresh process: make the scene, then time a pinhole and a blurred frame."""
    from dofsplat.bench.scenes import default_scene, dense_scene
    from dofsplat.scene.overrides import apply_overrides

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="dofsplat-scale-") as cache:
        os.environ["DOFSPLAT_CACHE_DIR"] = cache  # build the hierarchy: no earlier run's cache
        if sweep == "surfels":
            bench = dense_scene(value, SURFEL_SWEEP_SIZE, SURFEL_SWEEP_SIZE)
        else:
            bench = default_scene(value, value)
        scene = bench.scene
        renderer = Renderer()
        pinhole = apply_overrides(scene, aperture_radius=0.0)
        renderer.render(pinhole)  # upload, hierarchy
        setup_s = time.perf_counter() - start
        point: dict[str, Any] = {
            "sweep": sweep, "surfels": scene.surfel_count, "width": scene.camera.width,
            "height": scene.camera.height, "scene_s": bench.setup_s, "setup_s": setup_s,
        }
        blurred = apply_overrides(scene, aperture_radius=aperture_for_coc(
            scene, BLUR_COC_FRACTION * scene.camera.width))
        for name, view in (("pinhole", pinhole), ("blurred", blurred)):
            t = time_frames(renderer, view, repeats, budget_s)
            point[name] = {"frame_ms": t.frame_ms, "frames_timed": len(t.frames_ms),
                           "splats": t.stats["splats"], "layers": t.stats["layers"],
                           "max_coc_px": t.stats["max_coc_px"]}
        renderer.release()
    point["peak_rss_mib"] = peak_rss_mib()
    point["gl_renderer"] = renderer.gl_renderer
    return point


def peak_rss_mib() -> float:
    """This process's peak resident memory: Linux's VmHWM, which starts afresh at exec (unlike
    ``ru_maxrss``, which a spawned child inherits from the parent that forked it); elsewhere
    ``ru_maxrss`` (kilobytes on Linux, bytes on macOS)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024.0


def in_fresh_process(sweep: str, value: int, config: ScaleBenchConfig) -> dict[str, Any]:
    """``measure_point`` in a spawned process; a failure (also a crash) becomes the point's
    one-line ``error``."""
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        try:
            return pool.submit(measure_point, sweep, value, config.repeats,
                               config.point_budget_s).result()
        except Exception as err:
            text = str(err) if isinstance(err, DofsplatError) else f"{type(err).__name__}: {err}"
            return {"sweep": sweep, "value": value, "error": " ".join(text.split())}


METHOD = {
    "frame_ms": "median of up to `repeats` frames after one warm-up, each Renderer.render to "
                "ctx.finish(), LOD on (the default)",
    "setup_s": "from process start of the point to the end of its first (pinhole) frame: "
               "scene generation, area weights, LOD hierarchy build (empty cache), upload",
    "peak_rss_mib": "the point's process peak resident set (VmHWM); on a software rasteriser "
                    "GL buffers and render targets are host memory and are included",
    "blurred": f"aperture giving a largest CoC radius of {BLUR_COC_FRACTION:g} x image width",
    "surfels sweep": f"default layout, spacings scaled, {SURFEL_SWEEP_SIZE}^2 pixels",
    "resolution sweep": "the default scene",
}


def run(config: ScaleBenchConfig, out_dir: Path, *, plot: bool = True) -> dict[str, Any]:
    """Measure both sweeps; write ``scale[-quick].json`` (and ``.png``); return the result."""
    if plot:
        require_matplotlib()
    start = time.perf_counter()
    log(f"dofsplat bench scale ({config.mode}): surfels "
        f"{', '.join(f'{n:g}' for n in config.surfel_counts)} at {SURFEL_SWEEP_SIZE}^2; "
        f"sizes {', '.join(f'{s}^2' for s in config.sizes)}")
    points = []
    for sweep, values in (("surfels", config.surfel_counts), ("resolution", config.sizes)):
        for value in values:
            p = in_fresh_process(sweep, value, config)
            points.append(p)
            log(f"  {describe(p)}")
    gl = next((p["gl_renderer"] for p in points if "gl_renderer" in p), "unknown")
    result = {"benchmark": "scale", "mode": config.mode, "machine": machine_info(gl),
              "config": dataclasses.asdict(config), "method": METHOD, "points": points,
              "wall_s": time.perf_counter() - start}
    save_result(result, out_dir, report, plot_result if plot else None)
    return result


def describe(p: dict[str, Any]) -> str:
    if "error" in p:
        return f"{p['sweep']} {p['value']}: failed: {p['error']}"
    return (f"{p['surfels']:>9} surfels {p['width']:>4}x{p['height']:<4}: pinhole "
            f"{p['pinhole']['frame_ms']:8.1f} ms, blurred {p['blurred']['frame_ms']:8.1f} ms "
            f"({p['blurred']['layers']} layers), setup {p['setup_s']:5.1f} s, peak "
            f"{p['peak_rss_mib']:6.0f} MiB")


def report(result: dict[str, Any]) -> str:
    lines = [machine_line(result),
             f"{'sweep':>10} | {'surfels':>9} | {'image':>9} | {'pinhole ms':>10} | "
             f"{'blurred ms':>10} | {'setup s':>7} | {'peak MiB':>8}"]
    for p in result["points"]:
        if "error" in p:
            lines.append(f"{p['sweep']:>10} | {p['value']:>9} | failed: {p['error']}")
            continue
        lines.append(f"{p['sweep']:>10} | {p['surfels']:9d} | "
                     f"{p['width']:>4}x{p['height']:<4} | {p['pinhole']['frame_ms']:10.1f} | "
                     f"{p['blurred']['frame_ms']:10.1f} | {p['setup_s']:7.1f} | "
                     f"{p['peak_rss_mib']:8.0f}")
    return "\n".join(lines)


def plot_result(result: dict[str, Any], path: Path) -> Path:
    """Frame time (log-log) against surfel count and against pixel count, with peak memory."""
    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    for ax, sweep, key, label in (
            (axes[0], "surfels", lambda p: p["surfels"], "surfels"),
            (axes[1], "resolution", lambda p: p["width"] * p["height"], "pixels")):
        done = [p for p in result["points"] if p["sweep"] == sweep and "error" not in p]
        x = [key(p) for p in done]
        for frame, style in (("pinhole", "-o"), ("blurred", "-s")):
            ax.plot(x, [p[frame]["frame_ms"] for p in done], style, label=f"{frame} frame")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("median frame time (ms)")
        ax.grid(True, which="both", alpha=0.3)
        memory = ax.twinx()
        memory.plot(x, [p["peak_rss_mib"] for p in done], ":^", color="0.4",
                    label="peak memory")
        memory.set_ylabel("peak resident memory (MiB)")
        lines = ax.get_legend_handles_labels()
        extra = memory.get_legend_handles_labels()
        ax.legend(lines[0] + extra[0], lines[1] + extra[1], fontsize=8, loc="upper left")
        ax.set_title(f"vs {label}" + (f" ({SURFEL_SWEEP_SIZE}^2)" if sweep == "surfels"
                                      else " (default scene)"), fontsize=9)
    fig.suptitle(f"dofsplat bench scale ({result['mode']}) on "
                 f"{result['machine']['gl_renderer']}", fontsize=10)
    return save_figure(fig, path)


def main(*, quick: bool, out: Path) -> dict[str, Any]:
    """The ``dofsplat bench scale`` command."""
    return run(ScaleBenchConfig.quick() if quick else ScaleBenchConfig.full(), out)
