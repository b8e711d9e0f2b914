"""Batch rendering (dofsplat.batch): the spec, interpolation, frames and manifest, resuming,
failed frames, worker processes, and a run killed midway that a second run completes."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import MODELS, REPO

from dofsplat.batch.run import plan, run_batch
from dofsplat.batch.spec import apply_frame, frame_params, interpolate, load_spec
from dofsplat.cli import main
from dofsplat.errors import DofsplatError
from dofsplat.image_io import read_image

SCENE = """
[camera]
position = [0.0, 0.0, 2.0]
look_at  = [0.0, 0.0, 0.0]
width    = 48
height   = 36

[lens]
aperture_radius = 0.05
focus_distance  = 2.0

[[model]]
shape = "plane"
size = [1.0, 1.0]
spacing = 0.03
pattern = "checker"
color = [0.9, 0.2, 0.2]
color2 = [0.2, 0.3, 0.9]
rotate_deg = [90.0, 0.0, 0.0]

[[model]]
shape = "plane"
size = [3.0, 3.0]
spacing = 0.06
pattern = "checker"
rotate_deg = [90.0, 0.0, 0.0]
translate = [0.0, 0.0, -1.5]
"""

SPEC = """
scene  = "scene.toml"
frames = {frames}
output = "{output}"

[animate.focus_distance]
keys = [[0, 1.0], [{last}, 3.5]]
interpolation = "linear"

[animate.camera]
interpolation = "smooth"
keys = [{{ frame = 0, position = [0.0, 0.0, 2.0] }},
        {{ frame = {last}, position = [0.3, 0.1, 2.0], fov_y = 35.0 }}]
{extra}
"""


def _spec(tmp_path: Path, frames: int = 4, extra: str = "", output: str = "out/f_###.png",
          scene: str = SCENE) -> Path:
    (tmp_path / "scene.toml").write_text(scene)
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(frames=frames, last=frames - 1, extra=extra, output=output))
    return path


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # outputs are relative to the current folder
    return tmp_path


# --- the spec --------------------------------------------------------------------------------


def test_interpolation_kinds():
    f, v = np.array([0, 10, 20]), np.array([[0.0], [10.0], [0.0]])
    assert interpolate(f, v, "step", 9)[0] == 0.0 and interpolate(f, v, "step", 10)[0] == 10.0
    assert interpolate(f, v, "linear", 5)[0] == pytest.approx(5.0)
    # smooth: zero slope at every key, so an ease in and out (smoothstep between keys).
    assert interpolate(f, v, "smooth", 2.5)[0] == pytest.approx(10 * (3 * 0.25**2 - 2 * 0.25**3))
    assert interpolate(f, v, "cubic", 10)[0] == pytest.approx(10.0)
    assert interpolate(f, v, "cubic", 5)[0] > 5.0  # a spline bulges where lines would not
    assert 0.0 <= interpolate(f, v, "pchip", 5)[0] <= 10.0
    assert interpolate(f, v, "linear", -3)[0] == 0.0 and interpolate(f, v, "linear", 99)[0] == 0


def test_frame_params_focus_in_dioptres_and_camera(in_tmp):
    spec = load_spec(_spec(in_tmp, frames=5, extra="""
[animate.aperture_radius]
keys = [[0, 0.0], [2, 0.1], [4, 0.0]]
interpolation = "cubic"
"""))
    p0, p2, p4 = (frame_params(spec, i) for i in (0, 2, 4))
    assert p0["focus_distance"] == pytest.approx(1.0) and p4["focus_distance"] == 3.5
    # Linear in 1/P: halfway between 1/1 and 1/3.5.
    assert p2["focus_distance"] == pytest.approx(1 / ((1 + 1 / 3.5) / 2))
    assert p2["camera.position"] == pytest.approx([0.15, 0.05, 2.0])
    assert p2["camera.fov_y"] == pytest.approx(35.0)  # one key: held
    assert p2["aperture_radius"] == pytest.approx(0.1) and p0["aperture_radius"] == 0.0
    from dofsplat.scene.config import load_scene

    scene = apply_frame(load_scene(spec.scene_path), spec, p2, 2)
    assert scene.lens.focus_distance == pytest.approx(p2["focus_distance"])
    assert scene.camera.position == pytest.approx((0.15, 0.05, 2.0))


def test_focus_can_pull_to_infinity(in_tmp):
    path = _spec(in_tmp, frames=3)
    path.write_text(path.read_text().replace("[2, 3.5]", "[2, inf]"))
    spec = load_spec(path)
    assert frame_params(spec, 1)["focus_distance"] == pytest.approx(2.0)
    assert frame_params(spec, 2)["focus_distance"] == "inf"


@pytest.mark.parametrize("text, needles", [
    ("scene = 'scene.toml'\nframes = 0\n", ["'frames'", "1.."]),
    ("scene = 'nope.toml'\nframes = 2\n", ["'scene'", "not found"]),
    ("scene = 'scene.toml'\nframes = 2\nfps = 3\n", ["unknown key 'fps'"]),
    ("scene = 'scene.toml'\nframes = 2\noutput = 'a.png'\n", ["'output'", "'#'"]),
    ("scene = 'scene.toml'\nframes = 2\noutput = 'a_##.jpg'\n", ["'output'", ".png or .exr"]),
    ("scene = 'scene.toml'\nframes = 2\n[settings]\nwidht = 3\n",
     ["unknown key 'settings.widht'", "did you mean 'width'"]),
    ("scene = 'scene.toml'\nframes = 2\n[settings]\nwidth = 0\n", ["'settings.width'", "> 0"]),
    ("scene = 'scene.toml'\nframes = 2\n[animate.focus]\nkeys = [[0, 1]]\n",
     ["unknown key 'animate.focus'"]),
    ("scene = 'scene.toml'\nframes = 2\n[animate.focus_distance]\nkeys = [[3, 1], [1, 2]]\n",
     ["'animate.focus_distance.keys[1]'", "strictly increasing"]),
    ("scene = 'scene.toml'\nframes = 2\n[animate.focus_distance]\nkeys = [[0, -1]]\n",
     ["'animate.focus_distance.keys[0]'", "> 0"]),
    ("scene = 'scene.toml'\nframes = 2\n[animate.aperture_radius]\nkeys = [[0, 1]]\n"
     "interpolation = 'bezier'\n", ["'animate.aperture_radius.interpolation'", "pchip"]),
    ("scene = 'scene.toml'\nframes = 2\n[animate.camera]\nkeys = [{frame = 0, pos = [0, 0, 1]}]"
     "\n", ["unknown key 'animate.camera.keys[0].pos'"]),
    ("scene = 'scene.toml'\nframes = 2\n[animate.camera]\nkeys = [{frame = 0, up = [0, 0, 0]}]"
     "\n", ["'animate.camera.keys[0].up'", "all zeros"]),
])
def test_bad_specs_are_one_line_errors(in_tmp, text, needles):
    (in_tmp / "scene.toml").write_text(SCENE)
    path = in_tmp / "spec.toml"
    path.write_text(text)
    with pytest.raises(DofsplatError) as info:
        load_spec(path)
    message = str(info.value)
    assert "\n" not in message and "spec.toml" in message
    for needle in needles:
        assert needle in message, message


def test_a_frame_with_an_impossible_camera_fails_before_rendering(in_tmp):
    spec = _spec(in_tmp, frames=3, extra="")
    spec.write_text(spec.read_text().replace(
        "position = [0.3, 0.1, 2.0]", "position = [0.0, 0.0, 0.0]").replace(
        '"smooth"', '"step"'))
    with pytest.raises(DofsplatError, match=r"spec.toml: frame 2: .*camera.look_at"):
        run_batch(spec, progress=False)
    assert not (in_tmp / "out").exists() or not list((in_tmp / "out").glob("*.png"))


def test_the_shipped_focus_pull_spec_plans_24_frames():
    spec = load_spec(REPO / "scenes" / "batch" / "bunnies_focus_pull.toml")
    assert spec.frames == 24 and set(spec.tracks) == {"focus_distance", "camera.position"}
    if not (MODELS / "stanford-bunny.obj").is_file():
        pytest.skip(f"real models not found (expected in {MODELS})")
    todo, _ = plan(spec, force=True)  # checks every frame's camera and lens, renders nothing
    assert [t.frame for t in todo] == list(range(24))


# --- running ---------------------------------------------------------------------------------


def test_batch_renders_frames_and_manifest_then_skips_them(in_tmp, capsys):
    spec = _spec(in_tmp, frames=4)
    assert main(["batch", str(spec), "--quiet"]) == 0
    assert "4 frame(s) rendered, 0 already finished" in capsys.readouterr().out
    files = sorted((in_tmp / "out").glob("f_*.png"))
    assert [f.name for f in files] == [f"f_{i:03d}.png" for i in range(4)]
    manifest = json.loads((in_tmp / "out" / "manifest.json").read_text())
    assert manifest["complete"] and manifest["finished"] == 4 and manifest["failed"] == []
    for i, entry in enumerate(manifest["frames"]):
        assert entry["frame"] == i and entry["file"] == f"f_{i:03d}.png"
        assert entry["stats"]["width"] == 48 and entry["stats"]["frame_ms"] > 0
        assert "focus_distance" in entry["params"] and "camera.position" in entry["params"]
    # The focus pull shows: the frames differ.
    a, b = read_image(files[0]), read_image(files[-1])
    assert np.abs(a - b).mean() > 0.005
    mtimes = [f.stat().st_mtime_ns for f in files]

    assert main(["batch", str(spec), "--quiet"]) == 0
    assert "0 frame(s) rendered, 4 already finished" in capsys.readouterr().out
    assert [f.stat().st_mtime_ns for f in files] == mtimes
    # Changed settings change the frames: all are rendered again.
    summary = run_batch(spec, progress=False, overrides={"width": 32, "height": 24})
    assert summary["rendered"] == 4
    assert read_image(files[0]).shape == (24, 32, 3)


def test_a_rerun_removes_the_temporaries_a_killed_run_left(in_tmp):
    """A run killed between atomic_output's temporary and its rename (kill -9: no clean-up)
    leaves `.manifest.json.<random>` or `.f_000.png.<random>.png`; the next run of the same
    batch removes both and leaves other hidden files alone."""
    spec = _spec(in_tmp, frames=2, extra="[settings]\nwidth = 16\nheight = 12\n")
    out = in_tmp / "out"
    out.mkdir()
    stale = [out / ".manifest.json.k1ll3d", out / ".f_000.png.k1ll3d.png"]
    for path in stale:
        path.write_text("half")
    unrelated = out / ".keep"
    unrelated.write_text("mine")
    assert run_batch(spec, progress=False)["rendered"] == 2
    assert sorted(out.glob(".*")) == [unrelated]


@pytest.mark.parametrize(("args", "needle"), [
    (["-o", "/proc/f_##.png"], "/proc/manifest.json: cannot write in folder /proc"),
    (["--manifest", "/proc/m.json"], "/proc/m.json: cannot write in folder /proc"),
    (["-o", "/proc/f_##.png", "--manifest", "m.json"], "/proc/f_00.png: cannot write in folder"),
    (["--manifest", "out"], "out: is a folder"),
])
def test_unwritable_outputs_fail_the_run_before_any_frame(in_tmp, capsys, monkeypatch, args,
                                                          needle):
    from dofsplat.batch import run

    def no_render(*a, **k):
        raise AssertionError("a frame was rendered before the outputs were checked")

    monkeypatch.setattr(run, "run_local", no_render)
    (in_tmp / "out").mkdir()
    assert main(["batch", str(_spec(in_tmp)), "--quiet", *args]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dofsplat: error: ") and needle in err, err
    assert list((in_tmp / "out").iterdir()) == []


def test_a_failed_frame_is_reported_and_the_others_kept(in_tmp, capsys):
    spec = _spec(in_tmp, frames=4)
    (in_tmp / "out" / "f_002.png").mkdir(parents=True)  # frame 2 cannot be written
    assert main(["batch", str(spec), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "1 of 4 frames failed (2); first: frame 2:" in err and "is a folder" in err
    assert all((in_tmp / "out" / f"f_{i:03d}.png").is_file() for i in (0, 1, 3))
    manifest = json.loads((in_tmp / "out" / "manifest.json").read_text())
    assert [e["frame"] for e in manifest["frames"]] == [0, 1, 3]
    assert manifest["failed"][0]["frame"] == 2 and not manifest["complete"]
    (in_tmp / "out" / "f_002.png").rmdir()
    summary = run_batch(spec, progress=False)
    assert summary["rendered"] == 1 and summary["skipped"] == 3


def test_workers_render_the_same_frames(in_tmp):
    spec = _spec(in_tmp, frames=4, output="one/f_###.exr")
    run_batch(spec, progress=False)
    summary = run_batch(spec, jobs=2, progress=False, output="two/f_###.exr")
    assert summary["rendered"] == 4
    manifest = json.loads((in_tmp / "two" / "manifest.json").read_text())
    assert len({e["pid"] for e in manifest["frames"]}) == 2  # two workers took frames
    assert all(e["pid"] != os.getpid() for e in manifest["frames"])
    for i in range(4):
        a = read_image(in_tmp / "one" / f"f_{i:03d}.exr")
        b = read_image(in_tmp / "two" / f"f_{i:03d}.exr")
        np.testing.assert_allclose(a, b, atol=1e-5)


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_killed_run_resumes_with_only_the_missing_frames(in_tmp):
    """Kill -9 the batch (two workers) once a few frames exist; the workers exit by
    themselves; the re-run renders exactly the frames the manifest does not list and leaves
    the finished ones untouched."""
    frames = 16
    spec = _spec(in_tmp, frames=frames, extra='[settings]\nmethod = "accum"\nsamples = 6\n')
    proc = subprocess.Popen(
        [sys.executable, "-m", "dofsplat.cli", "batch", str(spec), "--jobs", "2", "--quiet"],
        cwd=in_tmp, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    out = in_tmp / "out"
    try:
        deadline = time.monotonic() + 120
        while len(list(out.glob("f_*.png"))) < 4:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no frames after 120 s"
            time.sleep(0.05)
        workers = _children(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(w) for w in workers), "orphaned workers kept running"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.stderr.close()
    manifest = json.loads((out / "manifest.json").read_text())
    done = {e["frame"] for e in manifest["frames"]}
    print("killed with", len(done), "frames done")
    assert 0 < len(done) < frames, "the run was not killed midway"
    before = {f: (out / f"f_{f:03d}.png").stat().st_mtime_ns for f in done}

    summary = run_batch(spec, progress=False)
    assert summary["skipped"] == len(done) and summary["rendered"] == frames - len(done)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and [e["frame"] for e in manifest["frames"]] == list(range(16))
    rerendered = {e["frame"] for e in manifest["frames"] if e["pid"] == os.getpid()}
    assert rerendered == set(range(frames)) - done
    assert {f: (out / f"f_{f:03d}.png").stat().st_mtime_ns for f in done} == before
    assert not list(out.glob(".*"))  # no temporary file left behind


def test_real_model_focus_pull_with_two_workers(in_tmp):
    if not (MODELS / "stanford-bunny.obj").is_file():
        pytest.skip(f"real models not found: stanford-bunny.obj (expected in {MODELS})")
    scene = (REPO / "scenes" / "bunnies.toml").read_text().replace(
        "../../shared/models/", MODELS.as_posix() + "/")
    scene = scene.replace('stanford-bunny.obj"', 'stanford-bunny.obj"\nmesh_samples = 6000')
    spec = _spec(in_tmp, frames=4, scene=scene, output="real/f_###.png")
    spec.write_text(spec.read_text().split("[animate.camera]")[0].replace(
        "[[0, 1.0], [3, 3.5]]", "[[0, 0.44], [3, 1.02]]"))
    summary = run_batch(spec, jobs=2, progress=False, overrides={"width": 64, "height": 48})
    assert summary["rendered"] == 4
    manifest = json.loads((in_tmp / "real" / "manifest.json").read_text())
    cocs = [e["stats"]["max_coc_px"] for e in manifest["frames"]]
    assert all(c > 0.5 and math.isfinite(c) for c in cocs)
