"""``dofsplat bench trade``: image error against frame time, one point per method and setting.

What a user trades (DESIGN §7): the fast method (``splat``) with LOD at several ``lod_bias``
values and without LOD, the lens-sampling ground truth (``accum``) with N = 4 … 256 samples,
and the image-space baseline (``postfilter``), each scored against ``accum`` with
``reference_samples`` (1024) samples by PSNR, SSIM and FLIP (:mod:`dofsplat.bench.metrics`).

Scenes: the default scene and the partial-occlusion scene with their own lenses, and a real scan
(``igea.ply``, when present) focused on its centre with a largest CoC of ``SCAN_COC_FRACTION``
of the image width (the mild cases); then the default scene and the scan again with a largest
CoC of ``STRONG_COC_FRACTION`` of the width (32 px at 320x240: the strong cases). For each
scene the summary finds the ``accum`` sample count whose error matches the fast method's
(interpolated in log N between the two measured counts that bracket it) and its time, so the
speed ratio is read at equal error.

Writes ``trade.json`` and ``trade.png`` (``trade-quick.*`` with ``--quick``).
"""

import dataclasses
import itertools
import math
import time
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
    timed,
)
from dofsplat.bench.metrics import image_errors, psnr_text, require_metrics
from dofsplat.bench.scenes import BenchScene, file_scene, scan_scene_or_note
from dofsplat.constants import DEFAULT_LOD_BIAS
from dofsplat.gl.renderer import Renderer
from dofsplat.scene.loading import DEFAULT_SCENE_PATH
from dofsplat.scene.overrides import apply_overrides

#: The scenes read from the repository's ``scenes/`` folder (shipped in the wheel).
SCENE_FILES = ("default.toml", "partial_occlusion.toml")
#: The scan's largest CoC radius, as a fraction of the image width.
SCAN_COC_FRACTION = 0.05
#: The strong-blur cases' largest CoC radius, as a fraction of the image width.
STRONG_COC_FRACTION = 0.1
#: The errors, each with the direction in which it improves (+1: higher is better).
METRICS = {"psnr_db": 1.0, "ssim": 1.0, "flip": -1.0}


@dataclass(frozen=True)
class TradeBenchConfig:
    """What one run measures. ``quick()`` and ``full()`` are the command line's two modes."""

    mode: str
    width: int
    height: int
    reference_samples: int  # lens samples of the ground truth
    accum_samples: tuple[int, ...]  # the accum settings measured against it
    lod_biases: tuple[float, ...]  # splat settings with LOD; one more without LOD
    repeats: int  # timed frames per point after the warm-up (fewer where the budget ends)
    point_budget_s: float
    scan: Path | None  # vertex PLY of the scan scenes; None: no shared folder found

    def __post_init__(self) -> None:
        if DEFAULT_LOD_BIAS not in self.lod_biases:  # the fast method the summary is about
            raise ValueError(f"lod_biases must include the default, {DEFAULT_LOD_BIAS:g}")

    @classmethod
    def quick(cls, scan: Path | None) -> "TradeBenchConfig":
        return cls("quick", 96, 72, reference_samples=64, accum_samples=(4, 16),
                   lod_biases=(DEFAULT_LOD_BIAS,), repeats=1, point_budget_s=1.0, scan=scan)

    @classmethod
    def full(cls, scan: Path | None) -> "TradeBenchConfig":
        return cls("full", 160, 120, reference_samples=1024,
                   accum_samples=(4, 8, 16, 32, 64, 128, 256),
                   lod_biases=(0.0625, DEFAULT_LOD_BIAS, 1.0, 4.0), repeats=5,
                   point_budget_s=5.0, scan=scan)

    def settings(self) -> list[dict[str, Any]]:
        """Every measured setting as renderer overrides, with a label. LOD settings first,
        then the level-0 ones (each change of ``lod`` uploads the splats again)."""
        out = [{"label": f"splat LOD {b:g}", "method": "splat", "lod": True, "lod_bias": b}
               for b in self.lod_biases]
        out.append({"label": "splat gaussian", "method": "splat", "lod": True,
                    "lod_bias": DEFAULT_LOD_BIAS, "kernel": "gaussian"})
        out.append({"label": "postfilter", "method": "postfilter", "lod": True})
        out.append({"label": "splat no LOD", "method": "splat", "lod": False})
        # The kernels' costs at the same splats: level 0 draws one list for both.
        out.append({"label": "gaussian no LOD", "method": "splat", "lod": False,
                    "kernel": "gaussian"})
        out += [{"label": f"accum {n}", "method": "accum", "lod": False, "samples": n}
                for n in self.accum_samples]
        return out


def _with_coc(bench: BenchScene, coc_fraction: float, width: int, name: str) -> BenchScene:
    """``bench`` with the aperture that gives it a largest CoC of ``coc_fraction`` of the
    width (its focus kept)."""
    aperture = aperture_for_coc(bench.scene, coc_fraction * width)
    return dataclasses.replace(bench, name=name,
                               scene=apply_overrides(bench.scene, aperture_radius=aperture),
                               description=f"{bench.description}, largest CoC "
                                           f"{coc_fraction * width:g} px")


def make_scenes(config: TradeBenchConfig, notes: list[str]) -> list[BenchScene]:
    """The mild cases, then the strong-blur ones."""
    folder = DEFAULT_SCENE_PATH.parent
    scenes = [file_scene(folder / name, config.width, config.height) for name in SCENE_FILES]
    strong = [_with_coc(scenes[0], STRONG_COC_FRACTION, config.width, "default strong")]
    scan = scan_scene_or_note(config.scan, config.width, config.height, notes)
    if scan is not None:
        scenes.append(_with_coc(scan, SCAN_COC_FRACTION, config.width, scan.name))
        strong.append(_with_coc(scan, STRONG_COC_FRACTION, config.width, f"{scan.name} strong"))
    return scenes + strong


# --- measuring ---------------------------------------------------------------------------------


def measure_scene(renderer: Renderer, bench: BenchScene,
                  config: TradeBenchConfig) -> dict[str, Any]:
    """The reference and every setting's time and errors on one scene."""
    reference_scene = apply_overrides(bench.scene, method="accum", lod=False,
                                      samples=config.reference_samples)
    points = []
    reference, reference_ms = None, 0.0
    uploaded: bool | None = None  # the LOD mode of the splats on the GPU
    for setting in config.settings():
        scene = apply_overrides(bench.scene, **{k: v for k, v in setting.items()
                                                if k != "label"})
        if setting["lod"] != uploaded:
            # Upload the splats (and build or load the hierarchy) outside the timed frames:
            # by the reference where its level 0 is uploaded, else by an untimed pinhole frame.
            if not setting["lod"]:
                reference, reference_ms = timed(lambda: renderer.render(reference_scene))
                log(f"  {bench.name}: reference accum {config.reference_samples}: "
                    f"{reference_ms / 1e3:.1f} s")
            else:
                renderer.render(apply_overrides(scene, aperture_radius=0.0, method="splat"))
            uploaded = setting["lod"]
        t = time_frames(renderer, scene, config.repeats, config.point_budget_s)
        points.append({**setting, "frame_ms": t.frame_ms, "frames_timed": len(t.frames_ms),
                       "from_warmup": t.from_warmup, "splats": t.stats["splats"],
                       "layers": t.stats["layers"], "max_coc_px": t.stats["max_coc_px"],
                       "image": t.image})
    for p in points:
        p.update(image_errors(p.pop("image"), reference))
        log(f"  {bench.name:>18} {p['label']:>16}: {p['frame_ms']:9.1f} ms, "
            f"{psnr_text(p['psnr_db'])}, SSIM {p['ssim']:.4f}, FLIP {p['flip']:.4f}")
    mark_pareto(points)
    camera, lens = bench.scene.camera, bench.scene.lens
    return {"name": bench.name, "description": bench.description,
            "surfels": bench.scene.surfel_count, "width": camera.width, "height": camera.height,
            "aperture_radius": lens.aperture_radius, "focus_distance": lens.focus_distance,
            "max_coc_px": max(p["max_coc_px"] for p in points),
            "reference_ms": reference_ms, "points": points,
            "fast": fast_vs_accum(points, f"splat LOD {DEFAULT_LOD_BIAS:g}"),
            "disc_over_gaussian": kernel_ratios(points)}


def kernel_ratios(points: list[dict[str, Any]]) -> dict[str, float]:
    """The disc kernel's frame time over the Gaussian kernel's: with LOD (each kernel's own
    cut, the disc's finer under blur: LOD_NODE_OVERLAP) and at the same splats (level 0)."""
    ms = {p["label"]: p["frame_ms"] for p in points}
    return {"lod": ms[f"splat LOD {DEFAULT_LOD_BIAS:g}"] / ms["splat gaussian"],
            "same_splats": ms["splat no LOD"] / ms["gaussian no LOD"]}


def pareto(points: list[dict[str, Any]], metric: str = "psnr_db") -> list[bool]:
    """Per point: no other point is at least as fast and as good by ``metric``, and better in
    one of the two."""
    sign = METRICS[metric]

    def dominates(q: dict[str, Any], p: dict[str, Any]) -> bool:
        faster, better = q["frame_ms"] - p["frame_ms"], sign * (q[metric] - p[metric])
        return faster <= 0 and better >= 0 and (faster < 0 or better > 0)

    return [not any(dominates(q, p) for q in points) for p in points]


def mark_pareto(points: list[dict[str, Any]]) -> None:
    """``pareto``: on the PSNR Pareto front."""
    for p, on_front in zip(points, pareto(points), strict=True):
        p["pareto"] = on_front


def matching_samples(accum: list[dict[str, Any]], value: float, metric: str) -> dict[str, Any]:
    """The accum sample count whose ``metric`` equals ``value``, and its frame time.

    Interpolated linearly in log2 N between the two measured counts that bracket ``value``
    (the error of a lens-sample average falls about as a power of N), and the time linearly in
    N. Where even the most samples measured are worse, the count is a lower bound ("beyond");
    where the fewest already match, an upper bound ("within")."""
    sign = METRICS[metric]
    accum = sorted(accum, key=lambda p: p["samples"])
    for lo, hi in itertools.pairwise(accum):
        q_lo, q_hi = sign * lo[metric], sign * hi[metric]
        if q_lo < sign * value <= q_hi:
            t = (sign * value - q_lo) / (q_hi - q_lo)
            samples = 2.0 ** ((1 - t) * math.log2(lo["samples"]) + t * math.log2(hi["samples"]))
            share = (samples - lo["samples"]) / (hi["samples"] - lo["samples"])
            ms = lo["frame_ms"] + share * (hi["frame_ms"] - lo["frame_ms"])
            return {"samples": samples, "frame_ms": ms, "bound": "interpolated"}
    if sign * accum[0][metric] >= sign * value:
        return {"samples": accum[0]["samples"], "frame_ms": accum[0]["frame_ms"],
                "bound": "within"}
    return {"samples": accum[-1]["samples"], "frame_ms": accum[-1]["frame_ms"], "bound": "beyond"}


def fast_vs_accum(points: list[dict[str, Any]], label: str) -> dict[str, Any]:
    """The fast method's time and, per metric, the accum sample count matching its error and
    how many times slower that accum frame is."""
    fast = next(p for p in points if p["label"] == label)
    accum = [p for p in points if p["method"] == "accum"]
    out: dict[str, Any] = {"label": label, "frame_ms": fast["frame_ms"]}
    for metric in METRICS:
        match = matching_samples(accum, fast[metric], metric)
        out[metric] = {"value": fast[metric], "accum_samples": match["samples"],
                       "accum_ms": match["frame_ms"], "bound": match["bound"],
                       "accum_over_fast": match["frame_ms"] / fast["frame_ms"]}
    return out


#: What the numbers mean, stored with them.
METHOD = {
    "reference": "accum with `reference_samples` Hammersley lens samples over level 0 (no LOD)",
    "errors": "psnr_db: dB over linear RGB, peak 1; ssim: scikit-image, displayed (clamped, "
              "sRGB) images; flip: mean LDR-FLIP, displayed images, 67 pixels per degree",
    "frame_ms": "median of up to `repeats` frames after one warm-up, each Renderer.render to "
                "ctx.finish(); from_warmup: one frame, the warm-up itself",
    "fast": "accum_samples: the accum sample count with the fast method's error, interpolated "
            "in log2 N between the bracketing measured counts (bound 'beyond': worse than the "
            "largest N measured, so a lower bound; 'within': better than the smallest); "
            "accum_ms interpolated linearly in N; accum_over_fast = accum_ms / fast frame_ms",
    "pareto": "no other setting is at least as fast and as high in PSNR, and better in one",
    "disc_over_gaussian": "frame_ms of the disc kernel over the Gaussian's: 'same_splats' at "
                          "level 0 (splat no LOD / gaussian no LOD, one draw list), 'lod' with "
                          "LOD at the default bias (each kernel's own cut)",
}


# --- the run -----------------------------------------------------------------------------------


def run(config: TradeBenchConfig, out_dir: Path, *, plot: bool = True,
        renderer: Renderer | None = None) -> dict[str, Any]:
    """Measure every scene; write ``trade[-quick].json`` (and ``.png``); return the result."""
    require_metrics()
    if plot:
        require_matplotlib()
    start = time.perf_counter()
    renderer = renderer or Renderer()
    notes: list[str] = []
    log(f"dofsplat bench trade ({config.mode}): {config.width}x{config.height}, reference "
        f"accum {config.reference_samples}, on {renderer.gl_renderer}")
    result: dict[str, Any] = {
        "benchmark": "trade", "mode": config.mode,
        "machine": machine_info(renderer.gl_renderer), "config": dataclasses.asdict(config),
        "method": METHOD, "scenes": [], "notes": notes,
    }
    for bench in make_scenes(config, notes):
        log(f"{bench.name}: {bench.scene.surfel_count} surfels ({bench.description})")
        result["scenes"].append(measure_scene(renderer, bench, config))
        renderer.release()
    result["wall_s"] = time.perf_counter() - start
    save_result(result, out_dir, report, plot_result if plot else None)
    return result


# --- output ------------------------------------------------------------------------------------


def describe_match(fast: dict[str, Any], metric: str = "psnr_db") -> str:
    """'accum ≈ 37 samples (4.1 s) matches its PSNR: 12x the time' and its bounded forms."""
    m = fast[metric]
    name = {"psnr_db": "PSNR", "ssim": "SSIM", "flip": "FLIP"}[metric]
    if m["bound"] == "within":
        return f"accum {m['accum_samples']:.0f} already matches its {name}"
    prefix = "more than " if m["bound"] == "beyond" else "≈ "
    return (f"accum {prefix}{m['accum_samples']:.0f} samples ({m['accum_ms'] / 1e3:.2g} s) "
            f"match its {name}: {'> ' if m['bound'] == 'beyond' else ''}"
            f"{m['accum_over_fast']:.1f}x its time")


def report(result: dict[str, Any]) -> str:
    """The result as plain-text tables."""
    lines = [machine_line(result)]
    for s in result["scenes"]:
        lines.append(f"\n{s['name']}: {s['surfels']} surfels, {s['width']}x{s['height']}, "
                     f"aperture {s['aperture_radius']:.4g}, reference "
                     f"{s['reference_ms'] / 1e3:.0f} s")
        lines.append(f"{'setting':>16} | {'ms':>9} | {'PSNR dB':>9} | {'SSIM':>6} | "
                     f"{'FLIP':>6} | Pareto")
        for p in s["points"]:
            mark = "*" if p["from_warmup"] else " "
            lines.append(f"{p['label']:>16} | {p['frame_ms']:8.1f}{mark} | "
                         f"{psnr_text(p['psnr_db'], 2, unit=''):>9} | "
                         f"{p['ssim']:6.4f} | {p['flip']:6.4f} | {'yes' if p['pareto'] else ''}")
        fast = s["fast"]
        lines.append(f"{fast['label']}: {fast['frame_ms']:.1f} ms; "
                     + "; ".join(describe_match(fast, m) for m in METRICS))
        ratio = s["disc_over_gaussian"]
        lines.append(f"disc kernel / Gaussian frame: {ratio['same_splats']:.2f}x at the same "
                     f"splats (level 0), {ratio['lod']:.2f}x with LOD (each kernel's cut)")
    lines.append("* timed by one frame, the warm-up (slower than the point's time budget)")
    lines.extend(f"note: {n}" for n in result["notes"])
    return "\n".join(lines)


def plot_result(result: dict[str, Any], path: Path) -> Path:
    """The chart of :func:`trade_figure`, written to ``path``."""
    return save_figure(trade_figure(result), path)


def trade_figure(result: dict[str, Any]) -> Any:
    """Per scene (columns): PSNR and FLIP (rows) against frame time, one point per setting;
    the accum series joined by a line, the Pareto front dashed, the fast method's match noted."""
    plt = pyplot()

    scenes = result["scenes"]
    fig, axes = plt.subplots(2, len(scenes), figsize=(5.2 * len(scenes), 8.4), squeeze=False)
    styles = {"splat": ("o", "C0"), "postfilter": ("s", "C3"), "accum": ("^", "C2")}
    for col, s in enumerate(scenes):
        for row, (metric, label) in enumerate((("psnr_db", "PSNR (dB) vs accum "
                                                 f"{result['config']['reference_samples']}"),
                                                ("flip", "mean FLIP error (lower is better)"))):
            ax = axes[row, col]
            accum = sorted((p for p in s["points"] if p["method"] == "accum"),
                           key=lambda p: p["samples"])
            ax.plot([p["frame_ms"] for p in accum], [p[metric] for p in accum], "-",
                    color="C2", alpha=0.5)
            for p in s["points"]:
                marker, color = styles[p["method"]]
                if p["method"] == "splat" and not p["lod"]:
                    marker, color = "D", "C1"
                ax.plot(p["frame_ms"], p[metric], marker, color=color)
                ax.annotate(p["label"].replace("splat ", ""), (p["frame_ms"], p[metric]),
                            textcoords="offset points", xytext=(4, 3), fontsize=7)
            front = sorted((p for p, on in zip(s["points"], pareto(s["points"], metric),
                                                strict=True) if on),
                           key=lambda p: p["frame_ms"])
            ax.plot([p["frame_ms"] for p in front], [p[metric] for p in front], "--",
                    color="0.5", lw=0.8, label="Pareto front")
            fast = s["fast"]
            match = fast[metric]
            # The fast method's point and the accum time at its error, joined by an arrow.
            ax.annotate(f"accum ≈ {match['accum_samples']:.0f}: "
                        f"{match['accum_over_fast']:.1f}x", xy=(match["accum_ms"], match["value"]),
                        xytext=(fast["frame_ms"], match["value"]), fontsize=7, color="C4",
                        va="top", arrowprops={"arrowstyle": "->", "color": "C4"})
            ax.set_title(f"{s['name']} ({s['surfels'] / 1e3:.0f}k surfels)\n"
                         f"{fast['label']}: {fast['frame_ms']:.0f} ms; "
                         f"{describe_match(fast, metric)}", fontsize=8)
            time_axis(ax, [p["frame_ms"] for p in s["points"]])
            ax.set_xlabel("median frame time (ms)")
            ax.set_ylabel(label)
            ax.grid(True, which="both", alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7, loc="lower right")
    first = scenes[0] if scenes else {"width": 0, "height": 0}
    fig.suptitle(f"dofsplat bench trade ({result['mode']}), {first['width']}x{first['height']}, "
                 f"on {result['machine']['gl_renderer']}", fontsize=10)
    fig.tight_layout()
    return fig


#: Frame-time axes spanning at most this many decades get 1-2-5 ticks, wider ones decades.
TICKS_125_DECADES = 2.5


def time_axis(ax: Any, times_ms: list[float]) -> None:
    """A log axis of frame times whose labels do not overlap: plain numbers at 1, 2, 5 times
    a power of ten (only the powers over a wide range), slanted; minor ticks unlabelled
    (matplotlib labels them, "2x10^2 3x10^2 ...", on axes spanning about a decade)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_xscale("log")
    decades = math.log10(max(times_ms) / min(times_ms)) if min(times_ms) > 0 else math.inf
    subs = (1.0, 2.0, 5.0) if decades <= TICKS_125_DECADES else (1.0,)
    ax.xaxis.set_major_locator(LogLocator(subs=subs))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.tick_params(axis="x", labelrotation=30, labelsize=8)


def main(*, quick: bool, out: Path, scan: Path | None) -> dict[str, Any]:
    """The ``dofsplat bench trade`` command."""
    config = TradeBenchConfig.quick(scan) if quick else TradeBenchConfig.full(scan)
    return run(config, out)


__all__ = ["TradeBenchConfig", "fast_vs_accum", "matching_samples", "run"]
