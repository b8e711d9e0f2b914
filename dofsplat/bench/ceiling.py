"""``dofsplat bench ceiling``: how close a frame comes to the raw rate of the GL implementation.

For one view, the splats the renderer draws (its LOD cut) are taken from the setup stage with
their screen centres and 3σ bounds, the very quads every layer pass draws. A trivial
program draws the same quads, instanced, with a constant fragment and additive blending into
an RGBA32F target (the accumulation format): the machine's limit for that many splats of that
size. Our frame peels ``layers`` visibility passes (one more when a pass comes back empty) and
accumulates them in groups of ``LAYERS_PER_PASS``, each pass drawing every splat's quad (the
peel mask rejects a later layer's fragments where it has no work, before they are shaded); so the
summary gives both our frame over one trivial draw and over as many trivial draws as our frame
makes. Pinhole and blurred frames of each scene.

Writes ``ceiling.json`` and ``ceiling.png`` (``ceiling-quick.*`` with ``--quick``).
"""

import dataclasses
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import moderngl
import numpy as np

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
from dofsplat.bench.scenes import BenchScene, default_scene, dense_scene
from dofsplat.constants import LAYERS_PER_PASS
from dofsplat.gl.context import on_own_context
from dofsplat.gl.passes import read_texture
from dofsplat.gl.renderer import Renderer
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.pipeline import layer_budget, unbounded_last_layer
from dofsplat.scene import Scene
from dofsplat.scene.overrides import apply_overrides
from dofsplat.view import View

#: The blurred frame's largest CoC radius, as a fraction of the image width.
BLUR_COC_FRACTION = 0.1


class TrivialSplatPass:
    """Instanced screen quads, constant fragments, additive blending: the raw splat rate."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        self.ctx, self.size = ctx, size
        ctx.__enter__()  # its GL objects are made on ctx, whichever context was current
        self.program = load_program(ctx, vertex="ceiling.vert", fragment="ceiling.frag")
        self.target = ctx.texture(size, 4, dtype="f4")
        self.framebuffer = ctx.framebuffer(color_attachments=[self.target])
        self.quads: moderngl.Buffer | None = None
        self.vao: moderngl.VertexArray | None = None
        self.count = 0

    @on_own_context
    def upload(self, center_px: np.ndarray, half_extent_px: np.ndarray) -> None:
        self.release_quads()
        rows = np.ascontiguousarray(np.hstack([center_px, half_extent_px]), np.float32)
        self.count = len(rows)
        self.quads = self.ctx.buffer(rows.tobytes() or bytes(16))
        self.vao = self.ctx.vertex_array(
            self.program, [(self.quads, "2f 2f/i", "in_center_px", "in_half_extent_px")])

    @on_own_context
    def draw(self) -> None:
        self.framebuffer.use()
        self.framebuffer.clear(0.0, 0.0, 0.0, 0.0)
        set_uniforms(self.program, {"viewport_px": tuple(float(v) for v in self.size)})
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        if self.count:
            self.vao.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=self.count)
        self.ctx.disable(moderngl.BLEND)

    @on_own_context
    def fragments(self) -> float:
        """Fragments shaded by the last draw (the blended alpha, summed)."""
        return float(read_texture(self.target)[..., 3].astype(np.float64).sum())

    @on_own_context
    def time_ms(self, repeats: int) -> float:
        """Median of ``repeats`` draws after one warm-up, each to ``ctx.finish()``."""
        times = []
        for i in range(repeats + 1):
            start = time.perf_counter()
            self.draw()
            self.ctx.finish()
            if i:
                times.append(1e3 * (time.perf_counter() - start))
        return statistics.median(times)

    @on_own_context
    def release_quads(self) -> None:
        for obj in (self.vao, self.quads):
            if obj is not None:
                obj.release()
        self.vao = self.quads = None

    @on_own_context
    def release(self) -> None:
        self.release_quads()
        self.framebuffer.release()
        self.target.release()


def drawn_quads(renderer: Renderer, scene: Scene, view: View) -> tuple[np.ndarray, np.ndarray]:
    """Centres and 3σ half extents (px) of the visible splats our view ``view`` of ``scene``
    draws, from the GL setup stage."""
    splats = renderer.setup(scene, view)
    indices = renderer.draw_list(scene, view).indices
    keep = indices[splats.visible[indices]]
    return splats.center_px[keep], splats.half_extent_px[keep]


def splat_draws(scene: Scene, view: View, layers: int) -> int:
    """Passes over every splat in our view: the visibility passes (one more than the layers
    when the last one came back empty, i.e. the budget was not spent; one fewer where the last
    layer is unbounded, which has none) and the accumulation groups."""
    budget = layer_budget(scene, view.blurred)
    visibility = layers + (1 if layers < budget else 0)
    if layers == budget and unbounded_last_layer(scene):
        visibility -= 1
    return visibility + math.ceil(layers / LAYERS_PER_PASS)


@dataclass(frozen=True)
class CeilingBenchConfig:
    """What one run measures. ``quick()`` and ``full()`` are the command line's two modes."""

    mode: str
    width: int
    height: int
    repeats: int
    point_budget_s: float
    dense_surfels: int | None  # a second, denser scene; None: the default scene only

    @classmethod
    def quick(cls) -> "CeilingBenchConfig":
        return cls("quick", 160, 120, repeats=3, point_budget_s=2.0, dense_surfels=None)

    @classmethod
    def full(cls) -> "CeilingBenchConfig":
        return cls("full", 320, 240, repeats=7, point_budget_s=10.0, dense_surfels=1_000_000)


def measure(renderer: Renderer, trivial: TrivialSplatPass, bench: BenchScene, blur: str,
            scene: Scene, config: CeilingBenchConfig) -> dict[str, Any]:
    ours = time_frames(renderer, scene, config.repeats, config.point_budget_s)
    view = renderer.views(scene)[0]
    center, half = drawn_quads(renderer, scene, view)
    trivial.upload(center, half)
    trivial_ms = trivial.time_ms(config.repeats)
    fragments = trivial.fragments()
    draws = splat_draws(scene, view, int(ours.stats["layers"]))
    point = {
        "scene": bench.name, "blur": blur, "surfels": scene.surfel_count,
        "max_coc_px": ours.stats["max_coc_px"], "splats": len(center),
        "mean_quad_px": fragments / max(len(center), 1), "fragments": fragments,
        "layers": ours.stats["layers"], "splat_draws": draws,
        "ours_ms": ours.frame_ms, "trivial_ms": trivial_ms,
        "trivial_splats_per_s": len(center) / (trivial_ms / 1e3),
        "trivial_fragments_per_s": fragments / (trivial_ms / 1e3),
        "ours_over_trivial": ours.frame_ms / trivial_ms,
        "ours_over_trivial_same_draws": ours.frame_ms / (trivial_ms * draws),
    }
    log(f"  {bench.name:>8} {blur:>8}: ours {ours.frame_ms:8.1f} ms ({point['layers']} layers, "
        f"{draws} splat draws); trivial {trivial_ms:7.1f} ms for {len(center)} splats of "
        f"{point['mean_quad_px']:.0f} px: {point['ours_over_trivial']:.1f}x one draw, "
        f"{point['ours_over_trivial_same_draws']:.2f}x as many draws")
    return point


METHOD = {
    "ours_ms": "median of up to `repeats` Renderer.render frames after a warm-up (setup, LOD "
               "selection, layers, resolve, read-back), each to ctx.finish()",
    "trivial_ms": "median of `repeats` instanced draws of the same splats' screen quads (the "
                  "3-sigma bounds our geometry shader emits, from the setup stage's transform "
                  "feedback), constant fragment, additive blending into RGBA32F, to ctx.finish()",
    "splat_draws": "passes over every splat in our frame: visibility passes (one more than the "
                   "layers unless the budget ran out) plus ceil(layers / LAYERS_PER_PASS) "
                   "accumulation passes",
    "ours_over_trivial": "ours_ms / trivial_ms: our frame in units of the raw rate",
    "ours_over_trivial_same_draws": "ours_ms / (trivial_ms * splat_draws): our cost per pass "
                                    "over the raw rate (1 = at the machine's limit)",
    "blurred": f"aperture giving a largest CoC radius of {BLUR_COC_FRACTION:g} x image width",
}


def run(config: CeilingBenchConfig, out_dir: Path, *, plot: bool = True,
        renderer: Renderer | None = None) -> dict[str, Any]:
    """Measure pinhole and blurred frames of each scene; write ``ceiling[-quick].json`` (and
    ``.png``); return the result."""
    if plot:
        require_matplotlib()
    start = time.perf_counter()
    renderer = renderer or Renderer()
    log(f"dofsplat bench ceiling ({config.mode}): {config.width}x{config.height}, on "
        f"{renderer.gl_renderer}")
    scenes = [default_scene(config.width, config.height)]
    if config.dense_surfels:
        scenes.append(dense_scene(config.dense_surfels, config.width, config.height,
                                  scenes[0].scene.surfel_count))
    trivial = TrivialSplatPass(renderer.ctx, (config.width, config.height))
    points = []
    try:
        for bench in scenes:
            blurred = apply_overrides(bench.scene, aperture_radius=aperture_for_coc(
                bench.scene, BLUR_COC_FRACTION * config.width))
            for blur, scene in (("pinhole", apply_overrides(bench.scene, aperture_radius=0.0)),
                                 ("blurred", blurred)):
                points.append(measure(renderer, trivial, bench, blur, scene, config))
            renderer.release()
    finally:
        trivial.release()
    result = {"benchmark": "ceiling", "mode": config.mode,
              "machine": machine_info(renderer.gl_renderer),
              "config": dataclasses.asdict(config), "method": METHOD, "points": points,
              "wall_s": time.perf_counter() - start}
    save_result(result, out_dir, report, plot_result if plot else None)
    return result


def report(result: dict[str, Any]) -> str:
    lines = [machine_line(result),
             f"{'scene':>8} {'blur':>8} | {'splats':>8} {'px/quad':>7} | {'ours ms':>8} "
             f"{'draws':>5} | {'trivial ms':>10} {'Msplat/s':>8} {'Mfrag/s':>8} | "
             f"{'ours/1 draw':>11} {'ours/same draws':>15}"]
    for p in result["points"]:
        lines.append(f"{p['scene']:>8} {p['blur']:>8} | {p['splats']:8d} "
                     f"{p['mean_quad_px']:7.0f} | {p['ours_ms']:8.1f} {p['splat_draws']:5d} | "
                     f"{p['trivial_ms']:10.1f} {p['trivial_splats_per_s'] / 1e6:8.2f} "
                     f"{p['trivial_fragments_per_s'] / 1e6:8.1f} | "
                     f"{p['ours_over_trivial']:10.1f}x {p['ours_over_trivial_same_draws']:14.2f}x")
    return "\n".join(lines)


def plot_result(result: dict[str, Any], path: Path) -> Path:
    """Bars: our frame time beside one trivial draw and as many trivial draws as ours makes."""
    plt = pyplot()

    points = result["points"]
    x = np.arange(len(points))
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(points), 4.4))
    width = 0.27
    ax.bar(x - width, [p["trivial_ms"] for p in points], width, label="trivial, one draw")
    ax.bar(x, [p["trivial_ms"] * p["splat_draws"] for p in points], width,
           label="trivial, as many draws as ours")
    ax.bar(x + width, [p["ours_ms"] for p in points], width, label="dofsplat frame")
    for i, p in enumerate(points):
        ax.annotate(f"{p['ours_over_trivial_same_draws']:.1f}x", (i + width, p["ours_ms"]),
                    ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, [f"{p['scene']}\n{p['blur']}\n{p['splats'] / 1e3:.0f}k splats"
                      for p in points], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("median time (ms)")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"dofsplat bench ceiling ({result['mode']}) on "
                 f"{result['machine']['gl_renderer']}", fontsize=9)
    return save_figure(fig, path)


def main(*, quick: bool, out: Path) -> dict[str, Any]:
    """The ``dofsplat bench ceiling`` command."""
    return run(CeilingBenchConfig.quick() if quick else CeilingBenchConfig.full(), out)
