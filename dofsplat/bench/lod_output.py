"""``dofsplat bench lod``'s output: the plain-text tables and the chart of a result."""

from pathlib import Path
from typing import Any

from dofsplat.bench.common import machine_line, pyplot, save_figure
from dofsplat.bench.metrics import IDENTICAL_DB, psnr_text

#: The blur (CoC radius, px) at which the summary compares the LOD frame with the pinhole frame.
SUMMARY_COC_PX = 32.0


def db_text(value: float | None) -> str:
    return "n/a" if value is None else psnr_text(value)


def report(result: dict[str, Any]) -> str:
    """The result as plain-text tables."""
    lines = [machine_line(result)]
    for s in result["scenes"]:
        lines.append(f"\n{s['name']}: {s['surfels']} surfels, {s['width']}x{s['height']}")
        lines.append(f"{'CoC px':>7} | {'LOD ms':>9} {'splats':>8} {'lay':>3} | "
                     f"{'no-LOD ms':>9} {'splats':>8} {'lay':>3} | {'speed-up':>8}")
        level0 = {p["coc_px"]: p for p in s["no_lod"]}
        for p in s["lod"]:
            q = level0.get(p["coc_px"], {})
            lines.append(f"{p['coc_px']:7g} | {_cell(p)} | {_cell(q)} | " + (
                f"{q['frame_ms'] / p['frame_ms']:7.1f}x" if "frame_ms" in q and "frame_ms" in p
                else f"{'':>8}"))
        if "hierarchy" in s:
            h = s["hierarchy"]
            lines.append(f"hierarchy: {h['nodes']} nodes; build_hierarchy "
                         f"{h['build_hierarchy_ms']:.0f} ms, load_or_build (warm cache) "
                         f"{h['load_or_build_warm_ms']:.0f} ms")
        summary = result["summary"][s["name"]]
        ratio = summary[f"lod_{SUMMARY_COC_PX:g}px_over_pinhole_no_lod"]
        if ratio is not None:
            lines.append(f"LOD at {SUMMARY_COC_PX:g} px / pinhole (no LOD): {ratio:.2f}; "
                         f"/ pinhole (LOD): "
                         f"{summary[f'lod_{SUMMARY_COC_PX:g}px_over_pinhole_lod']:.2f}")
    if result["psnr"]:
        lines.append(f"\nPSNR on {result['psnr']['scene']} (dB, RGB, peak 1)")
        lines.append(f"{'CoC px':>7} | {'LOD/no-LOD':>10} | {'LOD/accum':>9} | "
                     f"{'no-LOD/accum':>12} | samples")
        for r in result["psnr"]["levels"]:
            lines.append(f"{r['coc_px']:7g} | {db_text(r['lod_vs_no_lod_db']):>10} | "
                         f"{db_text(r['lod_vs_accum_db']):>9} | "
                         f"{db_text(r['no_lod_vs_accum_db']):>12} | {r['accum_samples']}")
    lines.append("* timed by one frame, the warm-up (slower than the point's time budget)")
    lines.extend(f"note: {n}" for n in result["notes"])
    return "\n".join(lines)


def _cell(p: dict[str, Any]) -> str:
    if "frame_ms" not in p:
        return f"{'skipped':>9} {'':>8} {'':>3}"
    mark = "*" if p["from_warmup"] else " "
    return f"{p['frame_ms']:8.1f}{mark} {p['splats']:8d} {p['layers']:3d}"


def plot_result(result: dict[str, Any], path: Path) -> Path:
    """Frame time vs CoC radius (log y), one line per scene x {LOD, no LOD}; and the PSNRs."""
    plt = pyplot()

    has_psnr = bool(result["psnr"])
    fig, axes = plt.subplots(1, 2 if has_psnr else 1, figsize=(12 if has_psnr else 7, 4.8),
                             squeeze=False)
    ax = axes[0, 0]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, s in enumerate(result["scenes"]):
        for key, style, label in (("lod", "-o", "LOD"), ("no_lod", "--s", "no LOD")):
            done = [p for p in s[key] if "frame_ms" in p]
            if done:
                ax.plot([p["coc_px"] for p in done], [p["frame_ms"] for p in done], style,
                        color=colors[i % len(colors)],
                        label=f"{s['name']} ({_count(s['surfels'])} surfels), {label}")
    coc = result["config"]["coc_px"]
    _coc_axis(ax, coc)
    ax.set_yscale("log")
    ax.set_xlabel("largest CoC radius (px)")
    ax.set_ylabel("median frame time (ms)")
    first = result["scenes"][0]
    ax.set_title(f"frame time vs blur, {first['width']}x{first['height']}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    if has_psnr:
        ax = axes[0, 1]
        levels = result["psnr"]["levels"]
        for key, label in (("lod_vs_accum_db", "LOD vs accum"),
                           ("no_lod_vs_accum_db", "no LOD vs accum"),
                           ("lod_vs_no_lod_db", "LOD vs no LOD")):
            # Identical images (no LOD vs the pinhole accum, which is the same view) are left out.
            done = [r for r in levels if r[key] is not None and r[key] < IDENTICAL_DB]
            ax.plot([r["coc_px"] for r in done], [r[key] for r in done], "-o", label=label)
        _coc_axis(ax, coc)
        ax.set_xlabel("largest CoC radius (px)")
        ax.set_ylabel("PSNR (dB, RGB, peak 1)")
        samples = max(r["accum_samples"] for r in levels)
        ax.set_title(f"{result['psnr']['scene']} scene; accum {samples} samples", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"dofsplat bench lod ({result['mode']}) on {result['machine']['gl_renderer']}",
                 fontsize=10)
    return save_figure(fig, path, dpi=120)


def _coc_axis(ax: Any, coc: list[float]) -> None:
    """CoC radii on a base-2 log axis that still shows 0 (the pinhole)."""
    from matplotlib.ticker import NullLocator

    ax.set_xscale("symlog", base=2, linthresh=2, linscale=0.5)
    ax.set_xticks(coc, [f"{c:g}" for c in coc])
    ax.xaxis.set_minor_locator(NullLocator())


def _count(n: int) -> str:
    return f"{n / 1e6:.2f}M" if n >= 1e6 else f"{n / 1e3:.0f}k" if n >= 1e3 else str(n)


