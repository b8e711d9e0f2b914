"""The command line: renders, stats, and one-line errors that leave nothing at the output."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dofsplat.cli import main
from dofsplat.image_io import read_image

SMALL = ["--width", "64", "--height", "48"]


def _run(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_render_default_scene_png_and_stats(tmp_path, capsys):
    out, stats = tmp_path / "a.png", tmp_path / "s.json"
    code, _, err = _run(["render", *SMALL, "-o", str(out), "--stats", str(stats),
                         "--repeat", "2"], capsys)
    assert code == 0, err
    image = read_image(out)
    assert image.shape == (48, 64, 3) and image.std() > 0.01
    data = json.loads(stats.read_text())
    for key in ("frame_ms", "splats", "max_coc_px", "gl_renderer", "method", "width", "height",
                "layers"):
        assert key in data
    assert data["width"] == 64 and data["height"] == 48 and data["splats"] > 1000
    assert data["frame_ms"] > 0 and data["max_coc_px"] > 1.0


def test_render_exr_is_linear_rgba(tmp_path, capsys):
    out = tmp_path / "a.exr"
    code, _, err = _run(["render", *SMALL, "--aperture-radius", "0", "-o", str(out)], capsys)
    assert code == 0, err
    image = read_image(out)
    assert image.shape == (48, 64, 4) and image.dtype == np.float32
    assert image[..., 3].min() >= 0.0 and image[..., 3].max() <= 1.0 + 1e-6


def _scene_file(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


BAD = {
    "missing scene": (lambda t: ["render", str(t / "nope.toml")], "nope.toml"),
    "unknown key": (lambda t: ["render", _scene_file(t, "[camera]\nfovy = 3\n")], "camera.fovy"),
    "negative aperture": (lambda t: ["render", "--aperture-radius", "-1"], "aperture_radius"),
    "focus zero": (lambda t: ["render", "--focus-distance", "0"], "focus_distance"),
    "width zero": (lambda t: ["render", "--width", "0"], "width"),
    "height zero": (lambda t: ["render", "--height", "0"], "height"),
    "missing model": (lambda t: ["render", _scene_file(t, '[[model]]\nfile = "no.ply"\n')],
                      "no.ply"),
    "malformed ply": (lambda t: ["render", _scene_file(t, '[[model]]\nfile = "bad.ply"\n')],
                      "bad.ply"),
    "nan coordinates": (lambda t: ["render", _scene_file(t, '[[model]]\nfile = "nan.ply"\n')],
                        "row 1"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, case):
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 9\n"
                                       b"property float x\nend_header\n\x00\x01")
    (tmp_path / "nan.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n0 nan 0\n1 0 0\n")
    make_args, needle = BAD[case]
    out = tmp_path / "out.png"
    code, _, err = _run([*make_args(tmp_path), "-o", str(out)], capsys)
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dofsplat: error:"), err
    assert needle in lines[0]
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.glob(".out*")) == []


def test_non_image_extension_fails_before_rendering(tmp_path, capsys):
    out = tmp_path / "out.txt"
    code, _, err = _run(["render", "-o", str(out)], capsys)
    assert code != 0 and "out.txt" in err and ".png" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_console_entry_point_runs(tmp_path):
    out = tmp_path / "c.png"
    proc = subprocess.run([sys.executable, "-m", "dofsplat.cli", "render", *SMALL, "-o", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.exists()
