"""Measure the alpha compositing of captures (issue 15's figures; docs/captures.md).

``quality``: on each sample capture scene (scenes/capture_*.toml) at a largest CoC radius of 8
and 32 px (the aperture solved by ``dofsplat.bench.common.aperture_for_coc``, focus as in the
scene), the fast method ("splat") and "postfilter" against "accum" with 256 lens samples: PSNR
and each method's frame time (median of warm frames). ``scale``: a procedural capture of N
splats (``make_sample_capture``) at 1280 x 720, pinhole and blurred: frame time, the CPU depth
sort's share, and the process's peak memory (VmHWM); run it in its own process (as the command
below does) so that VmHWM is its own. ``occlusion``: scenes/partial_occlusion.toml (a blurred
card over a sharp wall) with both planes as flat-Gaussian captures
(``dofsplat.captures.samples.flat_capture``): "splat" and "postfilter" against "accum" 256 over
the whole image, over the band where the card's blurred edge lies over the wall (the card alone
under accum covers BAND_COVERAGE[0] to BAND_COVERAGE[1] of the pixel: the wall behind it must
show through) and over the card's interior (covered beyond BAND_COVERAGE[1]).

    python tools/bench_captures.py quality -o docs/bench-captures-quality.json
    python tools/bench_captures.py scale -o docs/bench-captures-scale.json
    python tools/bench_captures.py occlusion -o docs/bench-captures-occlusion.json
"""

import argparse
import dataclasses
import sys
from pathlib import Path

from dofsplat.bench.common import aperture_for_coc, log, machine_info, time_frames, write_json
from dofsplat.bench.metrics import psnr
from dofsplat.bench.scale import peak_rss_mib
from dofsplat.scene.camera import Camera, Lens

REPO = Path(__file__).resolve().parents[1]
SCENES = ("capture_3dgs", "capture_2dgs", "capture_splat")
COCS_PX = (8.0, 32.0)
ACCUM_SAMPLES = 256
BIG_SPLATS = 1_000_000
BIG_SIZE = (1280, 720)
#: Coverage of the blurred card alone (accum) that puts a pixel in the occlusion band.
BAND_COVERAGE = (0.05, 0.95)
#: Frames timed per point at most, and the time budget of each point (s).
REPEATS, BUDGET_S = 5, 20.0


def quality(renderer, width: int, height: int) -> list[dict]:
    from dofsplat.scene.config import apply_overrides, load_scene

    rows = []
    for name in SCENES:
        base = apply_overrides(load_scene(REPO / "scenes" / f"{name}.toml"), width=width,
                               height=height)
        for coc in COCS_PX:
            scene = apply_overrides(base, aperture_radius=aperture_for_coc(base, coc))
            accum = time_frames(renderer, scene, 1, BUDGET_S, method="accum",
                                samples=ACCUM_SAMPLES)
            row = {"scene": name, "coc_px": coc, "aperture_radius": scene.lens.aperture_radius,
                   "accum_ms": accum.frame_ms}
            for method in ("splat", "postfilter"):
                t = time_frames(renderer, scene, REPEATS, BUDGET_S, method=method)
                row[f"{method}_psnr_db"] = psnr(t.image, accum.image)
                row[f"{method}_ms"] = t.frame_ms
                row[f"{method}_sort_ms"] = t.stats.get("sort_ms")
            log(f"{name} CoC {coc:g} px: splat {row['splat_psnr_db']:.1f} dB "
                f"{row['splat_ms']:.0f} ms, postfilter {row['postfilter_psnr_db']:.1f} dB "
                f"{row['postfilter_ms']:.0f} ms, accum {ACCUM_SAMPLES} {row['accum_ms']:.0f} ms")
            rows.append(row)
    return rows


def scale(renderer, splats: int) -> list[dict]:
    from dofsplat.captures.samples import make_sample_capture
    from dofsplat.scene import Model, Scene

    capture = make_sample_capture(splats=splats)
    camera = Camera(position=(0.35, 1.25, 2.6), look_at=(0.1, 0.3, -0.1), fov_y=40.0,
                    width=BIG_SIZE[0], height=BIG_SIZE[1])
    pinhole = Scene(camera=camera, models=[Model("capture", None, capture=capture)])
    rows = []
    for coc in (0.0, 8.0, 32.0):
        lens = Lens(aperture_radius=aperture_for_coc(
            dataclasses.replace(pinhole, lens=Lens(focus_distance=3.02)), coc),
            focus_distance=3.02)
        t = time_frames(renderer, dataclasses.replace(pinhole, lens=lens), REPEATS, BUDGET_S)
        peak = peak_rss_mib()  # VmHWM, MiB (the key has always said "mb")
        rows.append({"splats": len(capture), "coc_px": coc, "frame_ms": t.frame_ms,
                     "sort_ms": t.stats["sort_ms"], "drawn": t.stats["splats"],
                     "peak_memory_mb": peak})
        log(f"{len(capture)} splats {BIG_SIZE[0]}x{BIG_SIZE[1]} CoC {coc:g} px: "
            f"{t.frame_ms:.0f} ms (sort {t.stats['sort_ms']:.0f} ms), VmHWM {peak:.0f} MiB")
    return rows


def occlusion(renderer) -> list[dict]:
    from dofsplat.captures.samples import flat_capture
    from dofsplat.scene.config import load_scene

    surfels = load_scene(REPO / "scenes" / "partial_occlusion.toml")
    scene = dataclasses.replace(surfels, models=[
        dataclasses.replace(m, surfels=None, capture=flat_capture(m.surfels))
        for m in surfels.models])
    accum = time_frames(renderer, scene, 1, BUDGET_S, method="accum", samples=ACCUM_SAMPLES)
    card = dataclasses.replace(scene, models=[m for m in scene.models if m.name == "card"])
    coverage = renderer.render(card, method="accum", samples=ACCUM_SAMPLES)[..., 3]
    band = (coverage > BAND_COVERAGE[0]) & (coverage < BAND_COVERAGE[1])
    interior = coverage >= BAND_COVERAGE[1]
    row = {"scene": "partial_occlusion (flat-Gaussian captures)", "band_pixels": int(band.sum()),
           "interior_pixels": int(interior.sum()), "max_coc_px": accum.stats["max_coc_px"],
           "accum_ms": accum.frame_ms}
    for method in ("splat", "postfilter"):
        t = time_frames(renderer, scene, REPEATS, BUDGET_S, method=method)
        row[f"{method}_psnr_db"] = psnr(t.image, accum.image)
        row[f"{method}_band_psnr_db"] = psnr(t.image[band], accum.image[band])
        row[f"{method}_interior_psnr_db"] = psnr(t.image[interior], accum.image[interior])
        row[f"{method}_ms"] = t.frame_ms
        log(f"occlusion {method}: {row[f'{method}_psnr_db']:.1f} dB, edge band "
            f"{row[f'{method}_band_psnr_db']:.1f} dB ({band.sum()} px), card interior "
            f"{row[f'{method}_interior_psnr_db']:.1f} dB, {t.frame_ms:.0f} ms")
    return [row]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("part", choices=("quality", "scale", "occlusion"))
    parser.add_argument("-o", "--output", type=Path, required=True, help="JSON file")
    parser.add_argument("--size", default="320x240", help="quality: image size (WxH)")
    parser.add_argument("--splats", type=int, default=BIG_SPLATS, help="scale: splats")
    args = parser.parse_args()
    from dofsplat.gl.renderer import Renderer

    renderer = Renderer()
    width, height = (int(v) for v in args.size.split("x"))
    if args.part == "quality":
        rows = quality(renderer, width, height)
    elif args.part == "scale":
        rows = scale(renderer, args.splats)
    else:
        rows = occlusion(renderer)
    write_json(args.output, {"benchmark": f"captures-{args.part}",
                             "machine": machine_info(renderer.gl_renderer), "rows": rows})
    log(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
