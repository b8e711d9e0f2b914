"""``dofsplat bench lod``: frame time against the largest CoC radius, with and without LOD.

The claim under test (DESIGN §3 "LOD", §7): without LOD the fragment count, and so the frame
time, grows like the CoC variance times the surfel count; with LOD it stays about flat. For each
scene and each target CoC radius R (pixels) the aperture is solved from
``R = eta * a * max |1/z - 1/P|`` over the surfel centres in view, the focus distance kept
(R = 0 is the pinhole), and one series of frames is timed with LOD and one without.

Scenes: (a) the default scene; (b) the same layout with every shape's spacing shrunk until it has
at least a million surfels (its hierarchy build and warm-cache reload are timed too); (c) a real
scan (``igea.ply``: vertices only, normals, radii and area weights estimated here) when present.
On the default scene the LOD and no-LOD images are also scored against the lens-sampling
reference (``method="accum"``) at every blur level.

Without LOD a strongly blurred frame of a large scene takes minutes on a software rasteriser, so
a no-LOD point whose time, predicted from the last measured point of its series by
:func:`predicted_ms`, exceeds the frame cap is skipped and recorded as such. Each point is timed
with up to ``repeats`` frames after a warm-up while they fit in the point's time budget; a frame
longer than the whole budget is timed once, by its warm-up.

Writes ``lod.json`` and ``lod.png`` (``lod-quick.*`` with ``--quick``) into the output folder.
"""

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dofsplat import cache, lod
from dofsplat.bench.common import (
    FrameTiming,
    aperture_for_coc,
    coc_per_aperture,
    log,
    machine_info,
    require_matplotlib,
    save_result,
    time_frames,
    timed,
)
from dofsplat.bench.lod_output import SUMMARY_COC_PX, db_text, plot_result, report
from dofsplat.bench.metrics import psnr
from dofsplat.bench.scenes import (
    BenchScene,
    default_scene,
    dense_scene,
    scan_scene_or_note,
)
from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.scene.overrides import apply_overrides

#: The largest CoC radii (pixels) of the full benchmark, and the subset ``--quick`` runs.
FULL_COC_PX = (0.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
QUICK_COC_PX = (0.0, 4.0, 32.0)
#: Surfel count of the dense scene (b).
DENSE_SURFELS = 1_000_000

#: No-LOD cost model, only used to skip points predicted to be too slow: the fragments of a
#: splat grow with its footprint variance, ~ (1 + (R / 8 px)^2), and a blurred view peels
#: several layers, ~ 5x the single-layer pinhole view (fitted on llvmpipe, default scene:
#: within 30 % from 0 to 32 px; it overestimates at large R where the viewport clips splats).
COST_COC_SCALE_PX = 8.0
COST_BLURRED_FACTOR = 5.0


@dataclass(frozen=True)
class LodBenchConfig:
    """What one run measures. ``quick()`` and ``full()`` are the command line's two modes."""

    mode: str
    coc_px: tuple[float, ...]
    width: int
    height: int
    repeats: int  # timed frames per point after the warm-up (fewer where the budget ends)
    point_budget_s: float  # time allowed to the timed frames of one point
    frame_cap_s: float  # skip a no-LOD point whose frame is predicted slower than this ...
    psnr_frame_cap_s: float  # ... or, on the PSNR scene (its image is needed), than this
    accum_samples: int  # lens samples of the reference on the PSNR scene; 0: no PSNR
    dense_surfels: int | None  # surfels of scene (b); None: leave it out
    scan: Path | None  # vertex PLY of scene (c); None: no shared folder found
    lod_bias: float | None = None  # None: the scene's (the default, DEFAULT_LOD_BIAS)

    @classmethod
    def quick(cls, scan: Path | None) -> "LodBenchConfig":
        return cls("quick", QUICK_COC_PX, 96, 72, repeats=2, point_budget_s=2.0,
                   frame_cap_s=6.0, psnr_frame_cap_s=6.0, accum_samples=64,
                   dense_surfels=DENSE_SURFELS, scan=scan)

    @classmethod
    def full(cls, scan: Path | None) -> "LodBenchConfig":
        return cls("full", FULL_COC_PX, 160, 120, repeats=3, point_budget_s=6.0,
                   frame_cap_s=120.0, psnr_frame_cap_s=240.0, accum_samples=256,
                   dense_surfels=DENSE_SURFELS, scan=scan)


# --- measuring ---------------------------------------------------------------------------------


def _cost(coc_px: float) -> float:
    blurred = COST_BLURRED_FACTOR if coc_px > 0 else 1.0
    return blurred * (1.0 + (coc_px / COST_COC_SCALE_PX) ** 2)


def predicted_ms(measured_ms: float, measured_coc_px: float, coc_px: float) -> float:
    """No-LOD frame time at ``coc_px`` extrapolated from one measured at ``measured_coc_px``."""
    return measured_ms * _cost(coc_px) / _cost(measured_coc_px)


def _point(coc_px: float, aperture: float, use_lod: bool, t: FrameTiming) -> dict[str, Any]:
    s = t.stats
    return {
        "coc_px": coc_px, "aperture_radius": aperture, "lod": use_lod,
        "frame_ms": t.frame_ms, "warmup_ms": t.warmup_ms, "frames_ms": t.frames_ms,
        "frames_timed": len(t.frames_ms), "from_warmup": t.from_warmup,
        "splats": s["splats"], "splats_per_level": s["splats_per_level"], "layers": s["layers"],
        "max_coc_px": s["max_coc_px"], "surfels": s["surfels"],
    }


def measure_series(renderer: Renderer, bench: BenchScene, config: LodBenchConfig,
                   use_lod: bool) -> tuple[list[dict[str, Any]], dict[float, np.ndarray]]:
    """One scene's points at every CoC radius, with or without LOD; the images by radius."""
    points: list[dict[str, Any]] = []
    images: dict[float, np.ndarray] = {}
    cap_s = config.psnr_frame_cap_s if bench.psnr else config.frame_cap_s
    last: tuple[float, float] | None = None  # (CoC, frame ms) of the last measured point
    for coc in config.coc_px:
        aperture = aperture_for_coc(bench.scene, coc)
        label = f"  {bench.name:>8} {'LOD' if use_lod else 'no LOD':>6} R={coc:4g} px"
        if not use_lod and last is not None:
            guess = predicted_ms(last[1], last[0], coc)
            if guess > 1e3 * cap_s:
                points.append({"coc_px": coc, "aperture_radius": aperture, "lod": use_lod,
                               "skipped": f"predicted {guess / 1e3:.0f} s per frame, over the "
                               f"{cap_s:g} s cap", "predicted_ms": guess})
                log(f"{label}: skipped (predicted {guess / 1e3:.0f} s > {cap_s:g} s)")
                continue
        scene = apply_overrides(bench.scene, aperture_radius=aperture, lod=use_lod,
                                lod_bias=config.lod_bias)
        t = time_frames(renderer, scene, config.repeats, config.point_budget_s)
        points.append(_point(coc, aperture, use_lod, t))
        images[coc] = t.image
        last = (coc, t.frame_ms)
        log(f"{label}: {t.frame_ms:9.1f} ms ({len(t.frames_ms)} frames), "
            f"{t.stats['splats']} splats, {t.stats['layers']} layers, "
            f"max CoC {t.stats['max_coc_px']:.1f} px")
    return points, images


def hierarchy_times(scene: Scene) -> dict[str, Any]:
    """Time ``build_hierarchy`` and ``load_or_build`` on a warm cache, summed over the models
    (the renderer's LOD frames have already put every hierarchy in the cache)."""
    build_ms = reload_ms = 0.0
    nodes, hits = 0, True
    for model in scene.models:
        path = lod.cache_path(model.surfels)
        if not path.is_file():
            lod.load_or_build(model.surfels)  # warm it (a no-op where the cache is read-only)
        hits &= path.is_file()
        h, ms = timed(lambda m=model: lod.build_hierarchy(m.surfels))
        build_ms += ms
        nodes += len(h)
        _, ms = timed(lambda m=model: lod.load_or_build(m.surfels))
        reload_ms += ms
    return {"surfels": scene.surfel_count, "nodes": nodes, "build_hierarchy_ms": build_ms,
            "load_or_build_warm_ms": reload_ms, "cache_hit": hits, "cache_dir": cache.cache_dir()}


def measure_psnr(renderer: Renderer, bench: BenchScene, config: LodBenchConfig,
                 lod_images: dict[float, np.ndarray],
                 level0_images: dict[float, np.ndarray]) -> list[dict[str, Any]]:
    """Per blur level: PSNR of LOD vs no-LOD, and of each vs ``accum`` (the ground truth)."""
    rows = []
    for coc in config.coc_px:
        aperture = aperture_for_coc(bench.scene, coc)
        # accum draws level 0 (lod=False keeps the no-LOD series' upload: no re-upload)
        scene = apply_overrides(bench.scene, aperture_radius=aperture, method="accum",
                                samples=config.accum_samples, lod=False)
        reference, ms = timed(lambda s=scene: renderer.render(s))
        with_lod, level0 = lod_images.get(coc), level0_images.get(coc)
        row = {
            "coc_px": coc, "accum_samples": config.accum_samples if aperture > 0 else 1,
            "accum_ms": ms,
            "lod_vs_no_lod_db": None if with_lod is None or level0 is None
            else psnr(with_lod, level0),
            "lod_vs_accum_db": None if with_lod is None else psnr(with_lod, reference),
            "no_lod_vs_accum_db": None if level0 is None else psnr(level0, reference),
        }
        rows.append(row)
        log(f"  PSNR R={coc:4g} px: LOD/no-LOD {db_text(row['lod_vs_no_lod_db'])}, "
            f"LOD/accum {db_text(row['lod_vs_accum_db'])}, "
            f"no-LOD/accum {db_text(row['no_lod_vs_accum_db'])} ({ms / 1e3:.0f} s accum)")
    return rows


def _frame_ms(points: list[dict[str, Any]], coc: float) -> float | None:
    for p in points:
        if p["coc_px"] == coc and "frame_ms" in p:
            return p["frame_ms"]
    return None


def summarise(result: dict[str, Any]) -> dict[str, Any]:
    """Per scene: pinhole frame times, the LOD frame at ``SUMMARY_COC_PX`` and the slowest LOD
    frame over the pinhole frame (no LOD and LOD), and the no-LOD / LOD speed-up at every
    radius both measured."""
    out = {}
    for s in result["scenes"]:
        with_lod, level0 = s["lod"], s["no_lod"]
        pin_lod, pin_level0 = _frame_ms(with_lod, 0.0), _frame_ms(level0, 0.0)
        at = _frame_ms(with_lod, SUMMARY_COC_PX)
        worst = max((p for p in with_lod if "frame_ms" in p), key=lambda p: p["frame_ms"],
                    default=None)
        speedup = {}
        for p in with_lod:
            other = _frame_ms(level0, p["coc_px"])
            if "frame_ms" in p and other is not None:
                speedup[f"{p['coc_px']:g}"] = other / p["frame_ms"]
        out[s["name"]] = {
            "pinhole_no_lod_ms": pin_level0, "pinhole_lod_ms": pin_lod,
            f"lod_{SUMMARY_COC_PX:g}px_ms": at,
            f"lod_{SUMMARY_COC_PX:g}px_over_pinhole_no_lod": _ratio(at, pin_level0),
            f"lod_{SUMMARY_COC_PX:g}px_over_pinhole_lod": _ratio(at, pin_lod),
            "lod_slowest_ms": worst["frame_ms"] if worst else None,
            "lod_slowest_coc_px": worst["coc_px"] if worst else None,
            "lod_slowest_over_pinhole_lod": _ratio(worst["frame_ms"], pin_lod) if worst else None,
            "no_lod_over_lod_by_coc": speedup,
        }
    return out


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


#: What the numbers mean, stored with them.
METHOD = {
    "aperture": "a = R / (eta * max |1/z - 1/P|) over the surfel centres in the view frustum, "
                "focus distance kept; R = 0: pinhole",
    "frame_ms": "median of up to `repeats` frames after one warm-up, each Renderer.render to "
                "ctx.finish() (LOD selection, draw, resolve, read-back); frames are timed while "
                "they fit in `point_budget_s`; from_warmup: one frame, the warm-up itself",
    "skipped": "no-LOD points whose frame, extrapolated from the series' last measured point "
               "by the cost model (5 if blurred else 1) * (1 + (R / 8 px)^2), exceeds "
               "`frame_cap_s` (`psnr_frame_cap_s` on the PSNR scene)",
    "psnr": "dB over RGB, peak 1, linear values; 200 = identical images; accum = the mean of "
            "`accum_samples` sheared pinhole lens-sample views of level 0 (the ground truth)",
    "hierarchy": "build_hierarchy and load_or_build (warm cache) on every model of the dense "
                 "scene, summed",
}


# --- the run -----------------------------------------------------------------------------------


def make_scenes(config: LodBenchConfig, notes: list[str]) -> list[BenchScene]:
    scenes = [default_scene(config.width, config.height)]
    if config.dense_surfels is not None:
        scenes.append(dense_scene(config.dense_surfels, config.width, config.height,
                                  scenes[0].scene.surfel_count))
    scan = scan_scene_or_note(config.scan, config.width, config.height, notes)
    if scan is not None:
        scenes.append(scan)
    return scenes


def run(config: LodBenchConfig, out_dir: Path, *, plot: bool = True,
        renderer: Renderer | None = None) -> dict[str, Any]:
    """Measure everything ``config`` asks for; write ``lod[-quick].json`` (and ``.png``) into
    ``out_dir``; return the result."""
    if plot:
        require_matplotlib()
    start = time.perf_counter()
    renderer = renderer or Renderer()
    notes: list[str] = []
    log(f"dofsplat bench lod ({config.mode}): {config.width}x{config.height}, CoC "
        f"{', '.join(f'{c:g}' for c in config.coc_px)} px, on {renderer.gl_renderer}")
    scenes = make_scenes(config, notes)
    result: dict[str, Any] = {
        "benchmark": "lod", "mode": config.mode, "machine": machine_info(renderer.gl_renderer),
        "config": dataclasses.asdict(config), "method": METHOD, "scenes": [], "psnr": None,
        "notes": notes,
    }
    for bench in scenes:
        log(f"{bench.name}: {bench.scene.surfel_count} surfels ({bench.description}), "
            f"made in {bench.setup_s:.1f} s")
        entry: dict[str, Any] = {
            "name": bench.name, "description": bench.description,
            "surfels": bench.scene.surfel_count, "width": bench.scene.camera.width,
            "height": bench.scene.camera.height, "focus_distance": bench.scene.lens.focus_distance,
            "coc_px_per_aperture": coc_per_aperture(bench.scene), "setup_s": bench.setup_s,
            **bench.info,
        }
        entry["lod"], lod_images = measure_series(renderer, bench, config, True)
        if bench.time_hierarchy:
            entry["hierarchy"] = hierarchy_times(bench.scene)
            h = entry["hierarchy"]
            log(f"  hierarchy of {h['surfels']} surfels: build {h['build_hierarchy_ms']:.0f} ms, "
                f"warm-cache reload {h['load_or_build_warm_ms']:.0f} ms")
        entry["no_lod"], level0_images = measure_series(renderer, bench, config, False)
        if bench.psnr and config.accum_samples > 0:
            result["psnr"] = {"scene": bench.name, "levels": measure_psnr(
                renderer, bench, config, lod_images, level0_images)}
        result["scenes"].append(entry)
        renderer.release()  # drop this scene's splats before the next one is uploaded
    result["summary"] = summarise(result)
    result["wall_s"] = time.perf_counter() - start
    save_result(result, out_dir, report, plot_result if plot else None)
    return result


def main(*, quick: bool, out: Path, scan: Path | None) -> dict[str, Any]:
    """The ``dofsplat bench lod`` command."""
    return run(LodBenchConfig.quick(scan) if quick else LodBenchConfig.full(scan), out)
