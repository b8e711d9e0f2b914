"""Batch rendering on a Ray cluster (dofsplat.batch.ray_executor): frames that match the local
executor's, a worker killed midway, frames out of retries, a driver killed midway, and scene
files shipped through the object store. The cluster is local (two CPUs, on this machine), started
once for the module; one test starts its own through the command line, as a user would."""

import contextlib
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import ray
from PIL import Image
from test_batch import SCENE, _spec

from dofsplat.batch.ray_executor import (
    RayExecutor,
    _worker_resources,
    collect_scene_files,
    load_scene_files,
)
from dofsplat.batch.run import run_batch
from dofsplat.cli import main
from dofsplat.errors import DofsplatError
from dofsplat.image_io import read_image
from dofsplat.scene.config import load_scene

#: Slow enough frames (about 0.1 s each here) that a worker is still busy when the test kills it.
SLOW = '[settings]\nmethod = "accum"\nsamples = 8\n'


@pytest.fixture(scope="module")
def cluster():
    with pytest.MonkeyPatch.context() as env:
        env.setenv("RAY_USAGE_STATS_ENABLED", "0")  # nothing leaves this machine
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.ERROR)
        yield
        ray.shutdown()


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # outputs are relative to the current folder
    return tmp_path


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def _same_frames(a: Path, b: Path, frames: int) -> None:
    for i in range(frames):
        np.testing.assert_allclose(read_image(a / f"f_{i:03d}.exr"),
                                   read_image(b / f"f_{i:03d}.exr"), atol=1e-5)


def _kill_a_worker_after_the_first_frame(folder: Path) -> threading.Thread:
    """SIGKILL the worker process that rendered the first frame to finish, as soon as the
    manifest lists it (it still has frames queued then)."""

    def watch() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                frames = _manifest(folder)["frames"]
            except (OSError, ValueError):
                frames = []
            if frames:
                os.kill(frames[0]["pid"], signal.SIGKILL)
                return
            time.sleep(0.005)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


# --- with the module's cluster ---------------------------------------------------------------


def test_ray_workers_render_the_local_executors_frames(in_tmp, cluster):
    spec = _spec(in_tmp, frames=4, output="local/f_###.exr")
    overrides = {"width": 64, "height": 48}
    run_batch(spec, progress=False, overrides=overrides)
    summary = run_batch(spec, jobs=2, progress=False, overrides=overrides,
                        output="ray/f_###.exr", executor=RayExecutor())
    assert summary["rendered"] == 4
    manifest = _manifest(in_tmp / "ray")
    assert manifest["complete"] and [e["frame"] for e in manifest["frames"]] == [0, 1, 2, 3]
    workers = {e["worker"]["actor_id"] for e in manifest["frames"]}
    # Frames go to an actor once it answers `ready`; on a loaded machine the second actor can
    # come up after the first has rendered all four (seen once, with a benchmark running
    # beside the suite), so the split between the two is not asserted.
    assert 1 <= len(workers) <= 2
    for entry in manifest["frames"]:
        assert entry["pid"] != os.getpid() and entry["worker"]["host"]
        assert entry["stats"]["width"] == 64 and "attempts" not in entry
    _same_frames(in_tmp / "local", in_tmp / "ray", 4)


def test_a_killed_worker_s_frames_are_rendered_again(in_tmp, cluster):
    spec = _spec(in_tmp, frames=8, extra=SLOW, output="out/f_###.exr")
    watcher = _kill_a_worker_after_the_first_frame(in_tmp / "out")
    summary = run_batch(spec, jobs=2, progress=False, executor=RayExecutor(retries=2))
    watcher.join()
    assert summary["rendered"] == 8 and summary["failed"] == []
    manifest = _manifest(in_tmp / "out")
    assert manifest["complete"]
    assert any(e.get("attempts") == 2 for e in manifest["frames"])  # lost once, then done
    assert all((in_tmp / "out" / f"f_{i:03d}.exr").is_file() for i in range(8))


def test_frames_out_of_retries_are_reported_and_a_rerun_renders_only_them(in_tmp, cluster):
    spec = _spec(in_tmp, frames=8, extra=SLOW, output="out/f_###.exr")
    out = in_tmp / "out"
    watcher = _kill_a_worker_after_the_first_frame(out)
    lost = r"frames failed .* its Ray worker was lost \(tries: 1\); last lost: ActorDiedError"
    with pytest.raises(DofsplatError, match=lost):
        run_batch(spec, jobs=2, progress=False, executor=RayExecutor(retries=0))
    watcher.join()
    manifest = _manifest(out)
    failed = {f["frame"] for f in manifest["failed"]}
    done = {e["frame"] for e in manifest["frames"]}
    assert failed and done and failed | done == set(range(8)) and not failed & done
    before = {f: (out / f"f_{f:03d}.exr").stat().st_mtime_ns for f in done}

    summary = run_batch(spec, jobs=2, progress=False, executor=RayExecutor())
    assert summary["rendered"] == len(failed) and summary["skipped"] == len(done)
    assert _manifest(out)["complete"]
    assert {f: (out / f"f_{f:03d}.exr").stat().st_mtime_ns for f in done} == before


def test_a_scene_the_workers_cannot_load_fails_every_frame_in_one_line(in_tmp, cluster):
    (in_tmp / "junk.ply").write_text("not a ply file\n")
    scene = SCENE.split("[[model]]")[0] + '[[model]]\nfile = "junk.ply"\n'
    spec = _spec(in_tmp, frames=4, scene=scene)
    with pytest.raises(DofsplatError,
                       match=r"4 of 4 frames failed .*junk\.ply: not a readable PLY") as info:
        run_batch(spec, jobs=2, progress=False, executor=RayExecutor())
    assert "\n" not in str(info.value)
    assert [f["frame"] for f in _manifest(in_tmp / "out")["failed"]] == [0, 1, 2, 3]


def test_a_scene_shipped_through_the_object_store_renders_the_same(in_tmp, cluster):
    scene = _textured_scene(in_tmp / "assets")
    spec = _spec(in_tmp, frames=2, scene=scene, output="local/f_###.exr")
    run_batch(spec, progress=False)
    summary = run_batch(spec, jobs=2, progress=False, output="ray/f_###.exr",
                        executor=RayExecutor(ship_scene="object-store"))
    assert summary["rendered"] == 2
    _same_frames(in_tmp / "local", in_tmp / "ray", 2)


# --- the command line, with a cluster of its own ----------------------------------------------


def test_a_driver_killed_midway_resumes_with_only_the_missing_frames(in_tmp):
    """The command starts its own local cluster; SIGKILL it once 3 frames exist; the re-run
    renders exactly the frames the manifest lacks, and its output is the summary line only."""
    frames = 12
    spec = _spec(in_tmp, frames=frames, extra=SLOW)
    command = [sys.executable, "-m", "dofsplat.cli", "batch", str(spec), "--executor", "ray",
               "--jobs", "2", "--quiet"]
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    proc = subprocess.Popen(command, cwd=in_tmp, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    out = in_tmp / "out"
    try:
        deadline = time.monotonic() + 120
        while len(list(out.glob("f_*.png"))) < 3:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no frames after 120 s"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)  # the driver only: its cluster is left behind
        proc.wait(timeout=10)
    finally:
        with contextlib.suppress(ProcessLookupError):  # the cluster processes it started
            os.killpg(proc.pid, signal.SIGKILL)
        proc.stderr.close()
    done = {e["frame"] for e in _manifest(out)["frames"]}
    assert 0 < len(done) < frames, "the run was not killed midway"
    before = {f: (out / f"f_{f:03d}.png").stat().st_mtime_ns for f in done}

    rerun = subprocess.run(command, cwd=in_tmp, env=env, capture_output=True, text=True,
                           timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert rerun.stderr == ""
    assert rerun.stdout.startswith(f"{frames - len(done)} frame(s) rendered, {len(done)} "
                                   "already finished")
    manifest = _manifest(out)
    assert manifest["complete"] and [e["frame"] for e in manifest["frames"]] == list(range(12))
    assert {f: (out / f"f_{f:03d}.png").stat().st_mtime_ns for f in done} == before
    assert not list(out.glob(".*"))  # no temporary file left behind


@pytest.mark.parametrize(("args", "needle"), [
    (["--address", "127.0.0.1:6379"], "--address applies to --executor ray only"),
    (["--executor", "ray", "--address", "nowhere"],
     "--address must be auto or HOST:PORT (got 'nowhere')"),
    (["--executor", "ray", "--retries", "-1"], "--retries must be >= 0"),
])
def test_bad_cluster_options_are_one_line_errors(in_tmp, capsys, args, needle):
    spec = _spec(in_tmp, frames=2)
    assert main(["batch", str(spec), "--quiet", *args]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


def test_an_address_where_no_cluster_answers_is_a_one_line_error_at_once(in_tmp):
    """(In a process of its own: in this one, Ray is connected to the module's cluster.)"""
    spec = _spec(in_tmp, frames=2)
    run = subprocess.run([sys.executable, "-m", "dofsplat.cli", "batch", str(spec), "--quiet",
                          "--executor", "ray", "--address", "127.0.0.1:1"],
                         cwd=in_tmp, capture_output=True, text=True, timeout=30)
    assert run.returncode == 1 and run.stderr.count("\n") == 1, run.stderr
    assert "--address 127.0.0.1:1: no Ray cluster answers there" in run.stderr


def test_without_ray_the_error_says_what_to_install(in_tmp, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
    spec = _spec(in_tmp, frames=2)
    assert main(["batch", str(spec), "--executor", "ray"]) == 1
    assert "pip install 'dofsplat[cluster]'" in capsys.readouterr().err


class _Cluster:
    """What _worker_resources asks of Ray, for a cluster this machine is not."""

    def __init__(self, gpus: float, node_cpus: list[float]) -> None:
        self.gpus, self.node_cpus = gpus, node_cpus

    def cluster_resources(self) -> dict[str, float]:
        return {"CPU": sum(self.node_cpus), **({"GPU": self.gpus} if self.gpus else {})}

    def nodes(self) -> list[dict]:
        return [{"Alive": True, "Resources": {"CPU": c}} for c in self.node_cpus]


@pytest.mark.parametrize(("gpus", "node_cpus", "jobs", "options", "lp_threads"), [
    (2, [16], 2, {"num_cpus": 1, "num_gpus": 1.0}, None),  # a GPU each
    (2, [16], 3, {"num_cpus": 1, "num_gpus": 0.5}, None),  # two share each GPU
    (0, [2], 2, {"num_cpus": 1}, 1),  # this machine: cores / N, as --jobs
    (0, [16, 4], 4, {"num_cpus": 4}, 4),  # 5 each would leave the 4-core node unused: 4
    (0, [4], 8, {"num_cpus": 1}, 1),  # more workers than CPUs: some wait for room
])
def test_workers_ask_for_gpus_where_there_are_any_else_a_fair_share_of_cpus(
        gpus, node_cpus, jobs, options, lp_threads):
    assert _worker_resources(_Cluster(gpus, node_cpus), jobs) == (options, lp_threads)


# --- shipping scene files --------------------------------------------------------------------


def _textured_scene(folder: Path) -> str:
    """A scene (TOML text, for the spec's folder) with a textured OBJ quad from ``folder``,
    placed twice: its material library and its texture (in a subfolder) are files the OBJ
    names, not the scene."""
    (folder / "tex").mkdir(parents=True)
    texture = np.zeros((16, 16, 3), np.uint8)
    texture[:8], texture[8:] = (230, 40, 40), (40, 60, 230)
    Image.fromarray(texture).save(folder / "tex" / "quad.png")
    (folder / "quad.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd tex/quad.png\n")
    (folder / "quad.obj").write_text(
        "mtllib quad.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    models = "".join(f'\n[[model]]\nfile = "{folder.name}/quad.obj"\nmesh_samples = 3000\n'
                     f"scale = 0.4\ntranslate = [{x}, 0.0, 0.0]\n" for x in (-0.45, 0.45))
    return SCENE.split("[[model]]")[0] + models


def test_scene_files_carry_the_models_and_the_files_they_name(tmp_path):
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(_textured_scene(tmp_path / "assets"))
    here = load_scene(scene_path)
    shipped = collect_scene_files(scene_path)
    assert sorted(shipped.files) == ["m0/quad.mtl", "m0/quad.obj", "m0/tex/quad.png"]
    assert shipped.models == {0: "m0/quad.obj", 1: "m0/quad.obj"}  # one file, placed twice
    shutil.rmtree(tmp_path / "assets")  # a worker elsewhere has none of these files

    there = load_scene_files(shipped, tmp_path / "worker")
    assert there.path == scene_path and len(there.models) == 2
    for a, b in zip(here.models, there.models, strict=True):
        np.testing.assert_array_equal(a.surfels.position, b.surfels.position)
        np.testing.assert_array_equal(a.surfels.color, b.surfels.color)
    colors = there.models[0].surfels.color
    assert colors[:, 0].max() > 0.6 and colors[:, 2].max() > 0.6  # both halves of the texture
