"""``dofsplat bench accuracy``: every scene in ``scenes/`` with its own lens, scored against the
lens-sampling ground truth: the fast method with the disc kernel (the default) and with the
Gaussian kernel, and the postfilter baseline, by PSNR, SSIM and FLIP.

Each scene is rendered at its own aspect ratio with its width capped at ``max_width`` (the
reference's cost is ``reference_samples`` full frames). A scene whose model files are missing
(``shared/models`` not beside the repository) is skipped with a note. Writes ``accuracy.json``
(``accuracy-quick.json`` with ``--quick``); there is no chart (the report is the table).
"""

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dofsplat.bench.common import log, machine_info, save_result, timed
from dofsplat.bench.metrics import image_errors, require_metrics
from dofsplat.errors import DofsplatError
from dofsplat.gl.renderer import Renderer
from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene
from dofsplat.scene.overrides import apply_overrides

#: The settings scored, as renderer overrides.
SETTINGS = {
    "splat disc": {"method": "splat", "kernel": "disc"},
    "splat gaussian": {"method": "splat", "kernel": "gaussian"},
    "postfilter": {"method": "postfilter"},
}


@dataclass(frozen=True)
class AccuracyBenchConfig:
    mode: str
    max_width: int
    reference_samples: int

    @classmethod
    def quick(cls) -> "AccuracyBenchConfig":
        return cls("quick", 96, 32)

    @classmethod
    def full(cls) -> "AccuracyBenchConfig":
        return cls("full", 200, 256)


def scene_paths(folder: Path = DEFAULT_SCENE_PATH.parent) -> list[Path]:
    """The scene files of ``scenes/`` (not the batch specs below it)."""
    return sorted(folder.glob("*.toml"))


def measure_scene(renderer: Renderer, path: Path, config: AccuracyBenchConfig) -> dict[str, Any]:
    scene = load_scene(path)
    width = min(scene.camera.width, config.max_width)
    height = max(1, round(scene.camera.height * width / scene.camera.width))
    scene = apply_overrides(scene, width=width, height=height)
    reference, reference_ms = timed(lambda: renderer.render(
        scene, method="accum", samples=config.reference_samples))
    row: dict[str, Any] = {"scene": path.stem, "width": width, "height": height,
                           "surfels": scene.surfel_count, "reference_ms": reference_ms}
    for label, overrides in SETTINGS.items():
        image = renderer.render(apply_overrides(scene, **overrides))
        row[label] = image_errors(image, reference)
    row["max_coc_px"] = renderer.stats["max_coc_px"]
    renderer.release()
    fast, post = row["splat disc"]["psnr_db"], row["postfilter"]["psnr_db"]
    log(f"  {path.stem:>22} ({width}x{height}, CoC {row['max_coc_px']:.1f} px): disc "
        f"{fast:.2f} dB, gaussian {row['splat gaussian']['psnr_db']:.2f} dB, postfilter "
        f"{post:.2f} dB")
    return row


def report(result: dict[str, Any]) -> str:
    lines = [f"accuracy ({result['mode']}): PSNR dB / SSIM / FLIP against accum "
             f"{result['config']['reference_samples']}, on {result['machine']['gl_renderer']}",
             f"{'scene':>22} | {'size':>8} | {'CoC px':>6} | "
             + " | ".join(f"{label:>22}" for label in SETTINGS)]
    for row in result["scenes"]:
        cells = [f"{row[label]['psnr_db']:6.2f} {row[label]['ssim']:.3f} {row[label]['flip']:.3f}"
                 for label in SETTINGS]
        lines.append(f"{row['scene']:>22} | {row['width']:>3}x{row['height']:<4} | "
                     f"{row['max_coc_px']:6.1f} | " + " | ".join(f"{c:>22}" for c in cells))
    lines += [f"note: {n}" for n in result["notes"]]
    return "\n".join(lines)


def run(config: AccuracyBenchConfig, out_dir: Path, *, renderer: Renderer | None = None,
        paths: list[Path] | None = None) -> dict[str, Any]:
    require_metrics()
    start = time.perf_counter()
    renderer = renderer or Renderer()
    result: dict[str, Any] = {
        "benchmark": "accuracy", "mode": config.mode,
        "machine": machine_info(renderer.gl_renderer), "config": dataclasses.asdict(config),
        "metrics": "PSNR over linear RGB (peak 1); SSIM and FLIP on the sRGB image",
        "scenes": [], "notes": [],
    }
    log(f"dofsplat bench accuracy ({config.mode}): width <= {config.max_width}, reference "
        f"accum {config.reference_samples}, on {renderer.gl_renderer}")
    for path in paths if paths is not None else scene_paths():
        try:
            result["scenes"].append(measure_scene(renderer, path, config))
        except DofsplatError as err:  # a scene whose model files are not here
            result["notes"].append(f"{path.name} skipped: {err}")
            log(f"  {path.stem}: skipped ({err})")
    result["wall_s"] = time.perf_counter() - start
    save_result(result, out_dir, report, None)
    return result


def main(*, quick: bool, out: Path) -> dict[str, Any]:
    return run(AccuracyBenchConfig.quick() if quick else AccuracyBenchConfig.full(), out)
