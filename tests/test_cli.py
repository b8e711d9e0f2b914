"""The command line: renders, stats, and one-line errors that leave nothing at the output."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from dofsplat.cli import main
from dofsplat.errors import DofsplatError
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


def _cli(*args, cwd=None):
    """The command in a subprocess, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "dofsplat.cli", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dofsplat: error:"), err
    return lines[0]


# --- outputs checked before the work --------------------------------------------------------

UNWRITABLE = {
    "image in /proc": (lambda t: ["-o", "/proc/x.png"], "/proc/x.png"),
    "image is a folder": (lambda t: ["-o", str(t / "folder.png")], "folder.png: is a folder"),
    "stats in /proc": (lambda t: ["-o", str(t / "out.png"), "--stats", "/proc/s.json"],
                       "/proc/s.json"),
    "stats in a missing folder": (lambda t: ["-o", str(t / "out.png"),
                                             "--stats", str(t / "nodir" / "s.json")],
                                  "nodir does not exist"),
    "stats over the image": (lambda t: ["-o", str(t / "out.png"), "--stats",
                                        str(t / "." / "out.png")],
                             "-o and --stats name the same file"),
}


@pytest.mark.parametrize("case", UNWRITABLE)
def test_unwritable_outputs_fail_before_rendering(tmp_path, capsys, monkeypatch, case):
    from dofsplat.gl.renderer import Renderer

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before the outputs were checked")

    monkeypatch.setattr(Renderer, "render", no_render)
    (tmp_path / "folder.png").mkdir()
    make_args, needle = UNWRITABLE[case]
    code, out, err = _run(["render", *SMALL, *make_args(tmp_path)], capsys)
    line = _one_error_line(err)
    assert code != 0 and needle in line and "wrote" not in out
    assert "/." not in line  # names the user's path, not the hidden temporary file
    assert not (tmp_path / "out.png").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["folder.png"]


def test_image_in_an_unwritable_folder_names_the_image(tmp_path):
    from dofsplat.image_io import write_image

    with pytest.raises(DofsplatError, match=r"^/proc/x\.png: cannot write in folder /proc"):
        write_image("/proc/x.png", np.zeros((2, 2, 4), np.float32))


# --- GL limits at set-up ----------------------------------------------------------------------


def test_an_image_beyond_the_machine_is_refused_before_any_work(tmp_path):
    from dofsplat.gl.limits import available_memory_bytes, frame_memory_bytes

    side = 16384  # the scene schema's largest side
    available = available_memory_bytes()
    if available is None or frame_memory_bytes(side, side, 4, "float32", "splat") <= available:
        pytest.skip("this machine has the memory for a 16384x16384 frame")
    out = tmp_path / "big.png"
    start = time.perf_counter()
    proc = _cli("render", "--width", str(side), "--height", str(side), "-o", str(out))
    line = _one_error_line(proc.stderr)
    assert proc.returncode == 1 and "image size 16384x16384" in line and "GiB" in line
    assert time.perf_counter() - start < 60  # refused at set-up (it used to run for minutes)
    assert not out.exists()


# --- parse errors are one line --------------------------------------------------------------

PARSE_ERRORS = {
    "not an int": (["render", "--width", "abc"], "argument --width: invalid int value: 'abc'"),
    "nan focus": (["render", "--focus-distance", "nan"], "argument --focus-distance"),
    "-inf focus is a value": (["render", "--focus-distance", "-inf"],
                              "'focus_distance' must be > 0 (got -inf)"),
    "unknown kernel": (["render", "--kernel", "box"], "invalid choice: 'box'"),
    "no command": ([], "required: command"),
}


@pytest.mark.parametrize("case", PARSE_ERRORS)
def test_command_line_errors_are_one_line(tmp_path, case):
    args, needle = PARSE_ERRORS[case]
    out = tmp_path / "out.png"
    proc = _cli(*args, *(["-o", str(out)] if args else []))
    line = _one_error_line(proc.stderr)
    assert proc.returncode != 0 and needle in line and "usage:" not in proc.stderr
    assert not out.exists()


def test_help_says_the_defaults():
    render = _cli("render", "--help")
    assert render.returncode == 0 and render.stdout.startswith("usage: dofsplat render")
    assert "default: render.png" in " ".join(render.stdout.split())
    batch = " ".join(_cli("batch", "--help").stdout.split())
    assert "default: the spec's own scene" in batch and "the default scene" not in batch


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_before_or_after_the_command_shows_the_traceback(tmp_path, where):
    command = ["render", str(tmp_path / "nope.toml")]
    args = ["--debug", *command] if where == "before" else [*command, "--debug"]
    proc = _cli(*args)
    assert proc.returncode != 0
    assert "Traceback" in proc.stderr and "nope.toml: scene file not found" in proc.stderr


def test_without_debug_a_missing_scene_is_one_line(tmp_path):
    proc = _cli("render", str(tmp_path / "nope.toml"))
    assert "nope.toml: scene file not found" in _one_error_line(proc.stderr)


# --- what the options do -----------------------------------------------------------------


@pytest.mark.parametrize(("repeat", "frames"), [([], 1), (["--repeat", "1"], 2),
                                                (["--repeat", "3"], 4)])
def test_repeat_renders_a_warm_up_first(tmp_path, capsys, monkeypatch, repeat, frames):
    from dofsplat.gl.renderer import Renderer

    calls = []
    render_method = Renderer._render_method

    def counted(self, *args):
        calls.append(1)
        return render_method(self, *args)

    monkeypatch.setattr(Renderer, "_render_method", counted)
    stats = tmp_path / "s.json"
    code, _, err = _run(["render", *SMALL, "-o", str(tmp_path / "a.png"), "--stats", str(stats),
                         *repeat], capsys)
    assert code == 0, err
    assert len(calls) == frames
    assert json.loads(stats.read_text())["frame_ms"] > 0


def test_samples_without_accum_warns(tmp_path, capsys):
    code, _, err = _run(["render", *SMALL, "--samples", "8", "-o", str(tmp_path / "a.png")],
                        capsys)
    assert code == 0
    assert err.strip().splitlines() == [
        "dofsplat: warning: --samples applies to method accum only; ignored by method splat"]
    code, _, err = _run(["render", *SMALL, "--samples", "2", "--method", "accum",
                         "-o", str(tmp_path / "b.png")], capsys)
    assert code == 0 and err == ""


def test_a_model_file_that_is_a_folder_says_so(tmp_path, capsys):
    (tmp_path / "scan.ply").mkdir()
    scene = _scene_file(tmp_path, '[[model]]\nfile = "scan.ply"\n')
    code, _, err = _run(["render", scene, "-o", str(tmp_path / "a.png")], capsys)
    line = _one_error_line(err)
    assert code == 1 and "'model[0].file': is a folder, not a model file" in line
    assert "not found" not in line


# --- empty and degenerate inputs ------------------------------------------------------------


def _ply(rows: list[str]) -> str:
    return ("ply\nformat ascii 1.0\n"
            f"element vertex {len(rows)}\nproperty float x\nproperty float y\nproperty float z\n"
            "end_header\n" + "".join(f"{r}\n" for r in rows))


DEGENERATE = {
    "no models": ("", None, "s.toml: no [[model]]: the image is the background alone"),
    "one point": ("m.ply", _ply(["0 0 -3"]), "m.ply: a single point (no spacing to measure)"),
    "all points at one place": ("m.ply", _ply(["0 0 -3"] * 20), "all 20 points coincide"),
    "some duplicated points": (
        "m.ply", _ply(["0 0 -3"] * 20 + [f"{1 + i % 6 * 0.1} {i // 6 * 0.1} -3"
                                         for i in range(36)]),
        "20 of 56 points have 16 or more duplicates"),
    "mesh without faces": ("m.obj", "v 0 0 -3\nv 1 0 -3\nv 0 1 -3\n",
                           "m.obj: no faces: its 3 vertices are read as a point cloud"),
}


@pytest.mark.parametrize("case", DEGENERATE)
def test_degenerate_inputs_render_with_a_warning(tmp_path, capsys, case):
    name, content, needle = DEGENERATE[case]
    if name:
        (tmp_path / name).write_text(content)
    scene = _scene_file(tmp_path, f'[[model]]\nfile = "{name}"\n' if name else "")
    out = tmp_path / "a.png"
    code, _, err = _run(["render", scene, *SMALL, "-o", str(out)], capsys)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dofsplat: warning:") and needle in lines[0]
    assert out.is_file()


def test_a_ply_without_points_is_an_error(tmp_path, capsys):
    (tmp_path / "m.ply").write_text(_ply([]))
    scene = _scene_file(tmp_path, '[[model]]\nfile = "m.ply"\n')
    code, _, err = _run(["render", scene, "-o", str(tmp_path / "a.png")], capsys)
    assert code == 1 and "m.ply: no points (an empty vertex element)" in _one_error_line(err)
    assert not (tmp_path / "a.png").exists()
