"""The ``dofsplat bench`` parts run end to end on tiny configurations and write what they promise.

Only the machinery is checked (keys, counts, the CoC aimed at, skipping, the metrics, the
fragment count of the ceiling pass): frame times are never compared with thresholds in tests
(DESIGN §7). Every bench's chart is drawn: by the tiny runs, and by each ``plot_result`` on tiny
made-up results that reach its rarer branches (skipped and failed points, no PSNR series).
matplotlib is in the ``test`` extra, so the charts are never skipped.
"""

import dataclasses
import itertools
import json

import numpy as np
import pytest
from PIL import Image
from plyfile import PlyData, PlyElement

from dofsplat.bench import ceiling as bench_ceiling
from dofsplat.bench import lod as bench_lod
from dofsplat.bench import scale as bench_scale
from dofsplat.bench import trade as bench_trade
from dofsplat.constants import PINHOLE_LAYERS

POINT_KEYS = {"coc_px", "aperture_radius", "lod", "frame_ms", "warmup_ms", "frames_ms",
              "splats", "splats_per_level", "layers", "max_coc_px"}
MACHINE_KEYS = {"gl_renderer", "cpu", "cores", "python", "numpy", "moderngl", "date"}


def _write_scan(path):
    """A vertex-only PLY sphere with a tristrips element, like igea.ply."""
    rng = np.random.default_rng(1)
    p = rng.normal(size=(3000, 3))
    p = 0.1 * p / np.linalg.norm(p, axis=1, keepdims=True)
    vertex = np.array([tuple(r) for r in p], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    strips = np.array([(np.array([0, 1, 2, -1, 3, 4, 5], np.int32),)],
                      dtype=[("vertex_indices", "O")])
    PlyData([PlyElement.describe(vertex, "vertex"),
             PlyElement.describe(strips, "tristrips",
                                 len_types={"vertex_indices": "i4"},
                                 val_types={"vertex_indices": "i4"})]).write(str(path))


def test_bench_lod_tiny_run_writes_json_and_chart(renderer, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DOFSPLAT_CACHE_DIR", str(tmp_path / "cache"))
    scan = tmp_path / "scan.ply"
    _write_scan(scan)
    config = dataclasses.replace(
        bench_lod.LodBenchConfig.quick(scan), mode="test", coc_px=(0.0, 8.0), width=64,
        height=48, repeats=1, point_budget_s=1.0, accum_samples=4, dense_surfels=30_000,
        frame_cap_s=1e-6,  # every blurred no-LOD point but the PSNR scene's is skipped
        psnr_frame_cap_s=600.0)
    bench_lod.run(config, tmp_path / "out", plot=True, renderer=renderer)

    data = json.loads((tmp_path / "out" / "lod-test.json").read_text())
    assert set(data["machine"]) >= MACHINE_KEYS and data["machine"]["gl_renderer"]
    assert [s["name"] for s in data["scenes"]] == ["default", "dense", "scan"]
    for s in data["scenes"]:
        assert s["width"] == 64 and s["height"] == 48
        assert [p["coc_px"] for p in s["lod"]] == [0.0, 8.0]
        for p in s["lod"] + s["no_lod"][:1]:
            assert set(p) >= POINT_KEYS, p
            assert p["frame_ms"] > 0 and sum(p["splats_per_level"]) == p["splats"] > 0
        pinhole, blurred = s["lod"]
        assert pinhole["aperture_radius"] == 0 and pinhole["max_coc_px"] == 0
        assert blurred["max_coc_px"] == pytest.approx(8.0, rel=0.1)
    default, dense, scan_entry = data["scenes"]
    assert 30_000 <= dense["surfels"] < 60_000 and scan_entry["surfels"] == 3000
    # The PSNR scene's no-LOD series is complete; the others stop at the cap after the pinhole.
    assert all("frame_ms" in p for p in default["no_lod"])
    assert "skipped" in dense["no_lod"][1] and "skipped" in scan_entry["no_lod"][1]
    assert default["lod"][1]["layers"] > 1  # the blurred foreground shows what lies behind
    # LOD draws fewer splats than level 0 where the blur is large.
    assert default["lod"][1]["splats"] < default["no_lod"][1]["splats"] == default["surfels"]
    h = dense["hierarchy"]
    assert h["cache_hit"] and h["build_hierarchy_ms"] > 0 and h["load_or_build_warm_ms"] > 0
    assert h["nodes"] > dense["surfels"]

    levels = data["psnr"]["levels"]
    assert data["psnr"]["scene"] == "default" and [r["coc_px"] for r in levels] == [0.0, 8.0]
    for r in levels:
        assert r["lod_vs_no_lod_db"] > 20 and r["lod_vs_accum_db"] > 15
        assert r["no_lod_vs_accum_db"] > 15
    assert levels[0]["no_lod_vs_accum_db"] == 200.0  # pinhole: accum is the level-0 view
    summary = data["summary"]["default"]
    assert summary["no_lod_over_lod_by_coc"]["8"] > 0 and summary["pinhole_lod_ms"] > 0
    assert summary["lod_slowest_coc_px"] in (0.0, 8.0)
    _assert_png(tmp_path / "out" / "lod-test.png")
    out = capsys.readouterr().out
    assert f"default: {default['surfels']} surfels" in out
    assert "identical" in out and "200.0 dB" not in out  # the tables name identical images


# --- trade ---------------------------------------------------------------------------------------

def _accum(samples, psnrs, ms_per_sample=10.0):
    return [{"method": "accum", "samples": n, "psnr_db": db, "ssim": 1 - 1 / db,
             "flip": 1 / db, "frame_ms": ms_per_sample * n} for n, db in zip(samples, psnrs,
                                                                             strict=True)]


def test_matching_samples_interpolates_in_log_n_and_bounds_the_ends():
    accum = _accum([4, 16, 64], [20.0, 30.0, 40.0])
    # Half way between 20 and 30 dB: half way between log2 4 and log2 16, i.e. N = 8.
    match = bench_trade.matching_samples(accum, 25.0, "psnr_db")
    assert match["bound"] == "interpolated"
    assert match["samples"] == pytest.approx(8.0) and match["frame_ms"] == pytest.approx(80.0)
    # FLIP improves downwards: 1/25 lies between 1/20 and 1/30.
    flip = bench_trade.matching_samples(accum, 1 / 25.0, "flip")
    assert flip["bound"] == "interpolated" and 4 < flip["samples"] < 16
    assert bench_trade.matching_samples(accum, 45.0, "psnr_db")["bound"] == "beyond"
    within = bench_trade.matching_samples(accum, 15.0, "psnr_db")
    assert within["bound"] == "within" and within["samples"] == 4


def test_fast_vs_accum_and_pareto():
    points = [{"label": "splat LOD 0.25", "method": "splat", "psnr_db": 30.0, "ssim": 1 - 1 / 30,
               "flip": 1 / 30, "frame_ms": 20.0},
              {"label": "postfilter", "method": "postfilter", "psnr_db": 25.0,
               "ssim": 0.9, "flip": 0.1, "frame_ms": 30.0},
              *_accum([4, 16, 64], [20.0, 30.0, 40.0])]
    fast = bench_trade.fast_vs_accum(points, "splat LOD 0.25")
    assert fast["psnr_db"]["accum_samples"] == pytest.approx(16.0)
    assert fast["psnr_db"]["accum_over_fast"] == pytest.approx(160.0 / 20.0)
    bench_trade.mark_pareto(points)
    assert [p["pareto"] for p in points] == [True, False, False, False, True]


def test_bench_trade_tiny_run_scores_every_setting(renderer, tmp_path, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_DIR", str(tmp_path / "cache"))
    scan = tmp_path / "scan.ply"
    _write_scan(scan)
    config = bench_trade.TradeBenchConfig(
        "test", 48, 36, reference_samples=8, accum_samples=(2, 8), lod_biases=(0.25, 1.0),
        repeats=1, point_budget_s=0.5, scan=scan)
    bench_trade.run(config, tmp_path, plot=True, renderer=renderer)
    data = json.loads((tmp_path / "trade-test.json").read_text())
    assert set(data["machine"]) >= MACHINE_KEYS
    assert [s["name"] for s in data["scenes"]] == ["default", "partial_occlusion", "scan",
                                                   "default strong", "scan strong"]
    for s in data["scenes"][-2:]:  # the strong-blur cases: a largest CoC of 10 % of the width
        assert s["max_coc_px"] >= 0.95 * 0.1 * 48
    labels = ["splat LOD 0.25", "splat LOD 1", "splat gaussian", "postfilter", "splat no LOD",
              "gaussian no LOD", "accum 2", "accum 8"]
    for s in data["scenes"]:
        assert [p["label"] for p in s["points"]] == labels
        assert s["max_coc_px"] > 1  # every scene is blurred
        by_label = {p["label"]: p for p in s["points"]}
        for p in s["points"]:
            assert p["frame_ms"] > 0 and 0 < p["ssim"] <= 1 and 0 <= p["flip"] <= 1
        # accum with the reference's own samples is the reference: the metrics must say so.
        same = by_label["accum 8"]
        assert same["psnr_db"] == 200.0 and same["ssim"] == pytest.approx(1.0)
        assert same["flip"] == pytest.approx(0.0, abs=1e-6)
        assert by_label["accum 2"]["psnr_db"] < 100
        assert any(p["pareto"] for p in s["points"])
        assert s["fast"]["label"] == "splat LOD 0.25" and s["fast"]["psnr_db"]["accum_ms"] > 0
        ratios = s["disc_over_gaussian"]
        assert ratios["same_splats"] == pytest.approx(
            by_label["splat no LOD"]["frame_ms"] / by_label["gaussian no LOD"]["frame_ms"])
        assert by_label["splat no LOD"]["splats"] == by_label["gaussian no LOD"]["splats"]
    table = bench_trade.report(data)  # accum 8 is the reference itself: "identical"
    assert table.count("| identical |") == len(data["scenes"]) and "200.00" not in table
    assert table.count("at the same splats (level 0)") == len(data["scenes"])
    _assert_png(tmp_path / "trade-test.png")
    for ax in bench_trade.trade_figure(data).axes:
        assert not _overlapping_x_labels(ax), ax.get_title()


def _overlapping_x_labels(ax) -> list[str]:
    """The x tick labels (drawn, non-empty) whose boxes overlap the next one's."""
    ax.figure.canvas.draw()
    renderer = ax.figure.canvas.get_renderer()
    low, high = sorted(ax.get_xlim())
    ticks = ax.xaxis.get_major_ticks() + ax.xaxis.get_minor_ticks()
    boxes = sorted(((t.label1.get_window_extent(renderer), t.label1.get_text()) for t in ticks
                    if t.label1.get_visible() and t.label1.get_text()
                    and low <= t.get_loc() <= high), key=lambda box: box[0].x0)
    return [text for (a, text), (b, _) in itertools.pairwise(boxes) if a.x1 > b.x0]


@pytest.mark.parametrize("times_ms", [[190, 260, 1100, 3500], [60, 110, 700, 2500],
                                      [12, 85, 2000, 30000], [40, 95]])
def test_frame_time_axis_labels_do_not_overlap(times_ms):
    """The spans of ``bench trade --quick`` (about a decade: matplotlib labels every minor tick
    there) and of the full run."""
    from dofsplat.bench.common import pyplot

    fig, ax = pyplot().subplots(figsize=(5.2, 4.2))
    ax.plot(times_ms, range(len(times_ms)), "o")
    bench_trade.time_axis(ax, times_ms)
    fig.tight_layout()
    assert not _overlapping_x_labels(ax)
    assert len([t for t in ax.get_xticklabels() if t.get_text()]) >= 1
    pyplot().close(fig)


# --- ceiling -------------------------------------------------------------------------------------

def test_trivial_pass_shades_each_pixel_centre_inside_each_quad_once(renderer):
    """The ceiling's count of fragments is that of the quads: a pixel is shaded once per quad
    that holds its centre (quads clipped by the viewport), so the raw rate is for exactly these
    splats. Every quad edge lies a quarter pixel from the pixel centres, so that no rasteriser
    rounding can decide a pixel."""
    size = (40, 30)
    rng = np.random.default_rng(3)
    center = rng.integers([-5, -5], [45, 35], size=(200, 2)) + 0.25
    half = rng.integers(1, 25, size=(200, 2)) / 2.0
    trivial = bench_ceiling.TrivialSplatPass(renderer.ctx, size)
    trivial.upload(center, half)
    trivial.draw()
    px, py = np.arange(size[0]) + 0.5, np.arange(size[1]) + 0.5
    inside_x = (np.abs(px[None, :] - center[:, :1]) < half[:, :1]).sum(1)
    inside_y = (np.abs(py[None, :] - center[:, 1:]) < half[:, 1:]).sum(1)
    assert trivial.fragments() == float((inside_x * inside_y).sum()) > 0
    trivial.release()


def test_bench_ceiling_tiny_run(renderer, tmp_path):
    config = bench_ceiling.CeilingBenchConfig("test", 64, 48, repeats=1, point_budget_s=0.5,
                                              dense_surfels=None)
    bench_ceiling.run(config, tmp_path, plot=True, renderer=renderer)
    data = json.loads((tmp_path / "ceiling-test.json").read_text())
    _assert_png(tmp_path / "ceiling-test.png")
    assert set(data["machine"]) >= MACHINE_KEYS
    pinhole, blurred = data["points"]
    assert (pinhole["blur"], blurred["blur"]) == ("pinhole", "blurred")
    # the pinhole view peels PINHOLE_LAYERS layers, the last unbounded (no visibility pass of
    # its own), then accumulates them in one draw
    assert pinhole["layers"] == PINHOLE_LAYERS and pinhole["splat_draws"] == PINHOLE_LAYERS
    assert blurred["layers"] > 1 and blurred["splat_draws"] > pinhole["splat_draws"]
    assert blurred["max_coc_px"] == pytest.approx(0.1 * 64, rel=0.1)
    for p in data["points"]:
        assert p["splats"] > 0 and p["fragments"] > p["splats"] * 0.1
        assert p["ours_ms"] > 0 and p["trivial_ms"] > 0
    # LOD trades blurred splats for fewer, larger ones.
    assert blurred["splats"] < pinhole["splats"]
    assert blurred["mean_quad_px"] > pinhole["mean_quad_px"]


# --- scale ---------------------------------------------------------------------------------------

def test_bench_scale_tiny_run_measures_each_point_in_its_own_process(tmp_path):
    config = bench_scale.ScaleBenchConfig("test", surfel_counts=(3000,), sizes=(64,),
                                          repeats=1, point_budget_s=0.5)
    bench_scale.run(config, tmp_path, plot=True)
    data = json.loads((tmp_path / "scale-test.json").read_text())
    _assert_png(tmp_path / "scale-test.png")
    assert data["machine"]["gl_renderer"] != "unknown"
    surfels, resolution = data["points"]
    assert surfels["sweep"] == "surfels" and 3000 <= surfels["surfels"] < 6000
    assert surfels["width"] == surfels["height"] == bench_scale.SURFEL_SWEEP_SIZE
    assert resolution["width"] == resolution["height"] == 64
    for p in data["points"]:
        assert p["peak_rss_mib"] > 50 and p["setup_s"] > 0
        assert p["pinhole"]["frame_ms"] > 0 and p["blurred"]["layers"] > 1
        assert p["pinhole"]["max_coc_px"] == 0
        assert p["blurred"]["max_coc_px"] == pytest.approx(
            bench_scale.BLUR_COC_FRACTION * p["width"], rel=0.1)


def test_bench_command_rejects_an_unknown_part(capsys):
    from dofsplat.cli import main

    assert main(["bench", "lod", "nope"]) == 1
    assert "unknown benchmark part 'nope'" in capsys.readouterr().err


def test_bench_accuracy_tiny_run(renderer, tmp_path):
    from dofsplat.bench import accuracy as bench_accuracy
    from dofsplat.scene.config import DEFAULT_SCENE_PATH

    missing = tmp_path / "missing_model.toml"
    missing.write_text('[[model]]\nfile = "nowhere.ply"\n')
    config = bench_accuracy.AccuracyBenchConfig("test", 48, 4)
    bench_accuracy.run(config, tmp_path, renderer=renderer,
                       paths=[DEFAULT_SCENE_PATH.parent / "leakage.toml", missing])
    data = json.loads((tmp_path / "accuracy-test.json").read_text())
    assert set(data["machine"]) >= MACHINE_KEYS
    (row,) = data["scenes"]
    assert row["scene"] == "leakage" and row["width"] == 48 and row["max_coc_px"] > 1
    for label in bench_accuracy.SETTINGS:
        assert 0 < row[label]["ssim"] <= 1 and row[label]["psnr_db"] > 10
    assert len(data["notes"]) == 1 and "missing_model.toml skipped" in data["notes"][0]


# --- the charts, on tiny made-up results ---------------------------------------------------------

MACHINE = {"gl_renderer": "llvmpipe (test)"}


def _assert_png(path, min_size=(200, 150), min_bytes=10_000):
    """A PNG was written, is not empty (``min_bytes``: the charts hold axes, text and lines),
    decodes, is at least ``min_size`` pixels and not one colour."""
    assert path.stat().st_size > min_bytes, (path, path.stat().st_size)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as image:
        image.verify()
    with Image.open(path) as image:
        assert image.size[0] >= min_size[0] and image.size[1] >= min_size[1], image.size
        colours = image.convert("L").getextrema()
    assert colours[0] < colours[1]  # something was drawn on the white figure


def _lod_point(coc, ms, skipped=False):
    return {"coc_px": coc, "skipped": "over the cap"} if skipped else {"coc_px": coc,
                                                                        "frame_ms": ms}


@pytest.mark.parametrize("with_psnr", [True, False], ids=["with PSNR", "without PSNR"])
def test_lod_chart(tmp_path, with_psnr):
    coc = [0.0, 4.0, 16.0]
    result = {
        "mode": "test", "machine": MACHINE, "config": {"coc_px": coc},
        "scenes": [{"name": "default", "surfels": 52_000, "width": 64, "height": 48,
                    "lod": [_lod_point(c, 10.0 + c) for c in coc],
                    "no_lod": [_lod_point(0.0, 10.0), _lod_point(4.0, 30.0),
                               _lod_point(16.0, 0.0, skipped=True)]},
                   {"name": "scan", "surfels": 1_200_000, "width": 64, "height": 48,
                    "lod": [_lod_point(c, 20.0) for c in coc],
                    "no_lod": [_lod_point(c, 0.0, skipped=True) for c in coc]}],
        "psnr": {"scene": "default", "levels": [
            {"coc_px": c, "accum_samples": 4, "lod_vs_accum_db": 30.0 - c,
             "no_lod_vs_accum_db": 200.0 if c == 0 else 32.0 - c, "lod_vs_no_lod_db": None}
            for c in coc]} if with_psnr else {},
    }
    _assert_png(bench_lod.plot_result(result, tmp_path / "lod.png"))


def test_scale_chart(tmp_path):
    def point(sweep, surfels, size, ms):
        return {"sweep": sweep, "surfels": surfels, "width": size, "height": size,
                "peak_rss_mib": 300.0 + surfels / 1e4, "pinhole": {"frame_ms": ms},
                "blurred": {"frame_ms": 3 * ms}}

    result = {"mode": "test", "machine": MACHINE, "points": [
        point("surfels", 10_000, 128, 5.0), point("surfels", 100_000, 128, 40.0),
        {"sweep": "surfels", "surfels": 1_000_000, "error": "out of memory"},
        point("resolution", 50_000, 64, 8.0), point("resolution", 50_000, 256, 60.0)]}
    _assert_png(bench_scale.plot_result(result, tmp_path / "scale.png"))


def test_ceiling_chart(tmp_path):
    def point(scene, blur, ours, trivial, draws):
        return {"scene": scene, "blur": blur, "splats": 40_000, "ours_ms": ours,
                "trivial_ms": trivial, "splat_draws": draws,
                "ours_over_trivial_same_draws": ours / (trivial * draws)}

    result = {"mode": "test", "machine": MACHINE,
              "points": [point("default", "pinhole", 12.0, 2.0, 3),
                         point("default", "blurred", 80.0, 6.0, 9)]}
    _assert_png(bench_ceiling.plot_result(result, tmp_path / "ceiling.png"))


def test_trade_chart(tmp_path):
    def scene(name):
        points = [{"label": "splat LOD 0.25", "method": "splat", "lod": True, "psnr_db": 30.0,
                   "ssim": 0.97, "flip": 0.05, "frame_ms": 20.0},
                  {"label": "splat no LOD", "method": "splat", "lod": False, "psnr_db": 31.0,
                   "ssim": 0.975, "flip": 0.045, "frame_ms": 90.0},
                  {"label": "postfilter", "method": "postfilter", "lod": True, "psnr_db": 25.0,
                   "ssim": 0.9, "flip": 0.1, "frame_ms": 30.0},
                  *[dict(p, label=f"accum {p['samples']}", lod=False)
                    for p in _accum([4, 16, 64], [20.0, 30.0, 40.0])]]
        bench_trade.mark_pareto(points)
        return {"name": name, "surfels": 52_000, "width": 48, "height": 36, "points": points,
                "fast": bench_trade.fast_vs_accum(points, "splat LOD 0.25")}

    result = {"mode": "test", "machine": MACHINE, "config": {"reference_samples": 256},
              "scenes": [scene("default"), scene("scan strong")]}
    _assert_png(bench_trade.plot_result(result, tmp_path / "trade.png"))
