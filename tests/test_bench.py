"""``dofsplat bench lod`` runs end to end on a tiny configuration and writes what it promises.

Only the machinery is checked (keys, counts, the CoC it aimed at, skipping): frame times are
never compared with thresholds in tests (DESIGN §7).
"""

import dataclasses
import importlib.util
import json

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from dofsplat.bench import lod as bench_lod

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
    plot = importlib.util.find_spec("matplotlib") is not None
    config = dataclasses.replace(
        bench_lod.LodBenchConfig.quick(scan), mode="test", coc_px=(0.0, 8.0), width=64,
        height=48, repeats=1, point_budget_s=1.0, accum_samples=4, dense_surfels=30_000,
        frame_cap_s=1e-6,  # every blurred no-LOD point but the PSNR scene's is skipped
        psnr_frame_cap_s=600.0)
    bench_lod.run(config, tmp_path / "out", plot=plot, renderer=renderer)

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
    if plot:
        assert (tmp_path / "out" / "lod-test.png").stat().st_size > 10_000
    assert f"default: {default['surfels']} surfels" in capsys.readouterr().out
