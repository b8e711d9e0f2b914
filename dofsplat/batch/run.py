"""Running a batch: every frame's parameters checked first, then the frames still to do rendered
in this process (``jobs=1``) or by ``jobs`` worker processes (spawned, each with its own
headless Renderer and its own copy of the scene), with a tqdm progress bar. Another executor
(:class:`dofsplat.batch.ray_executor.RayExecutor`: the frames on a Ray cluster) takes the same
tasks and reports to the same ``finished`` callback, so planning, the manifest and resuming are
this module's whatever renders the frames.

Resumable: each image is written atomically (temporary file, then rename, by
``dofsplat.image_io.write_image``) and the manifest is rewritten atomically after every finished
frame, so a run killed at any moment loses at most the frames in flight. A frame counts as
finished when its image exists and the manifest holds an entry for it with the same inputs
(scene file, settings and the frame's own parameters, hashed); those are skipped, the rest are
rendered. A worker whose parent process is gone exits at once.

A frame that fails is recorded in the manifest with its one-line error; the others go on and
are kept, and the run ends with an error naming the failed frames.
"""

import dataclasses
import json
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dofsplat.atomic import remove_stale_temporaries
from dofsplat.batch.spec import (
    BatchSpec,
    apply_frame,
    check_output,
    default_manifest,
    frame_digest,
    frame_params,
    load_spec,
    scene_without_models,
)
from dofsplat.errors import DofsplatError
from dofsplat.jsonfile import json_ready, write_json_atomic
from dofsplat.output_paths import check_folder_takes_files, check_writable
from dofsplat.progress import quiet as no_progress_bars
from dofsplat.progress import set_quiet as set_progress_quiet
from dofsplat.scene import Scene

#: How often (s) a worker checks that the process that started it is still there.
PARENT_POLL_S = 0.5


@dataclass(frozen=True)
class FrameTask:
    frame: int
    params: dict
    path: str
    digest: str


#: Takes each frame's result (``frame`` and ``stats``, or ``frame`` and a one-line ``error``).
Finished = Callable[[dict[str, Any]], None]
#: Renders the tasks with at most ``jobs`` workers, passing each result to ``finished``.
Executor = Callable[[BatchSpec, list[FrameTask], int, Finished], None]


# --- one frame ---------------------------------------------------------------------------------


def one_line(err: BaseException) -> str:
    text = str(err) if isinstance(err, DofsplatError) else f"{type(err).__name__}: {err}"
    return " ".join(text.split())


class FrameRenderer:
    """A spec's scene, loaded once, and a Renderer: renders one frame at a time.

    ``scene`` is the spec's scene already loaded (a Ray worker builds it from files shipped to
    it); by default it is loaded from ``spec.scene_path``."""

    def __init__(self, spec: BatchSpec, scene: Scene | None = None) -> None:
        from dofsplat.gl.renderer import Renderer
        from dofsplat.scene.loading import load_scene

        self.spec = spec
        self.scene = scene if scene is not None else load_scene(self.spec.scene_path)
        self.renderer = Renderer()

    def draw(self, task: FrameTask) -> dict[str, Any]:
        """The frame's result with its image (``image``, linear RGBA) for the caller to write:
        a Ray worker sends it back to the driver, which writes it."""
        start = time.perf_counter()
        scene = apply_frame(self.scene, self.spec, task.params, task.frame)
        image = self.renderer.render(scene)
        return {"frame": task.frame, "stats": json_ready(dict(self.renderer.stats), "string"),
                "seconds": time.perf_counter() - start, "pid": os.getpid(), "image": image}

    def render(self, task: FrameTask) -> dict[str, Any]:
        """Render the frame and write its image (``seconds`` includes the writing)."""
        from dofsplat.image_io import write_image

        start = time.perf_counter()
        result = self.draw(task)
        write_image(task.path, result.pop("image"))
        return {**result, "seconds": time.perf_counter() - start}


def attempt_frame(get_renderer: Callable[[], FrameRenderer], task: FrameTask,
             render: Callable[[FrameRenderer, FrameTask], dict[str, Any]] = FrameRenderer.render
             ) -> dict[str, Any]:
    """Render one frame (``render``: FrameRenderer.render, or .draw to keep the image); every
    failure becomes a result with a one-line ``error`` and the stage it failed at."""
    try:
        renderer = get_renderer()
    except Exception as err:
        return {"frame": task.frame, "error": one_line(err), "stage": "load"}
    try:
        return render(renderer, task)
    except Exception as err:
        return {"frame": task.frame, "error": one_line(err), "stage": "render"}


def fail_rest(result: dict[str, Any], tasks: list[FrameTask], finished: Finished) -> None:
    """After a failure every frame would share (the scene cannot load): the same error for
    each of ``tasks``."""
    for task in tasks:
        finished({**result, "frame": task.frame})


# --- worker processes --------------------------------------------------------------------------

_worker_state: dict[str, Any] = {}


def _worker_init(parent_pid: int, spec: BatchSpec, lp_threads: int | None) -> None:
    """Runs first in each worker: share the cores between the workers' software rasterisers
    (Mesa llvmpipe reads LP_NUM_THREADS), and exit as soon as the parent is gone (killed): an
    orphan must not go on rendering, or hang on a queue nobody writes to."""
    if lp_threads and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(lp_threads)
    set_progress_quiet()  # the parent's bar counts the frames
    _worker_state["spec"] = spec

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(3)

    threading.Thread(target=watch, daemon=True, name="dofsplat-parent-watch").start()


def _worker_renderer() -> FrameRenderer:
    if "renderer" not in _worker_state:
        _worker_state["renderer"] = FrameRenderer(_worker_state["spec"])
    return _worker_state["renderer"]


def _worker_frame(task: FrameTask) -> dict[str, Any]:
    return attempt_frame(_worker_renderer, task)


# --- manifest ----------------------------------------------------------------------------------


def read_manifest(path: Path) -> dict[int, dict]:
    """The frame entries of an existing manifest (frame -> entry); none if absent or unreadable
    (then every frame whose entry is missing is rendered again)."""
    try:
        data = json.loads(path.read_text())
        return {int(e["frame"]): e for e in data.get("frames", []) if "frame" in e}
    except (OSError, ValueError, TypeError, AttributeError, KeyError):
        return {}


def _manifest(spec: BatchSpec, entries: dict[int, dict], failed: dict[int, str]) -> dict:
    done = [e for f, e in sorted(entries.items()) if f not in failed and "stats" in e]
    return {
        "spec": str(spec.path),
        "scene": str(spec.scene_path),
        "output": spec.output,
        "frame_count": spec.frames,
        "settings": json_ready(spec.settings, "string"),
        "finished": len(done),
        "complete": len(done) == spec.frames,
        "failed": [{"frame": f, "error": e} for f, e in sorted(failed.items())],
        "frames": done,
    }


# --- the run -----------------------------------------------------------------------------------


def plan(spec: BatchSpec, force: bool = False) -> tuple[list[FrameTask], dict[int, dict]]:
    """Check every frame's parameters (a bad one fails the run before anything renders) and
    split the frames into tasks to render and entries of finished frames to keep."""
    base_scene = scene_without_models(spec)
    base = spec.digest_base
    previous = {} if force else read_manifest(spec.manifest)
    todo, kept = [], {}
    for frame in range(spec.frames):
        params = frame_params(spec, frame)
        apply_frame(base_scene, spec, params, frame)  # validates; the result is dropped
        path = spec.frame_path(frame)
        digest = frame_digest(base, params)
        entry = previous.get(frame)
        if entry is not None and entry.get("digest") == digest and path.is_file():
            kept[frame] = entry
        else:
            todo.append(FrameTask(frame, params, str(path), digest))
    return todo, kept


def _prepare_output_folders(spec: BatchSpec, todo: list[FrameTask]) -> None:
    """Make the manifest's and the frames' folders and check that they take files, before any
    frame renders: an unwritable output fails the run at once, naming it. (A frame whose own
    path cannot be written, e.g. a folder of its name, fails alone and the others go on.)"""
    first_frame_in = {Path(t.path).parent: Path(t.path) for t in reversed(todo)}
    for folder, path in {spec.manifest.parent: spec.manifest, **first_frame_in}.items():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise DofsplatError(f"{path}: cannot make folder {folder} "
                                f"({err.strerror or err})") from None
    check_writable(spec.manifest)
    for folder, path in first_frame_in.items():
        if folder != spec.manifest.parent:
            check_folder_takes_files(folder, path)


def _remove_stale_temporaries(manifest: Path, tasks: list[FrameTask]) -> None:
    """Temporary files a killed run left beside the manifest and the frames it was writing
    (write_json_atomic's and write_image's, through atomic_output)."""
    remove_stale_temporaries(manifest)
    for task in tasks:
        path = Path(task.path)
        remove_stale_temporaries(path, suffix=path.suffix)


def run_batch(spec_path: str | Path, *, jobs: int = 1, force: bool = False,
              progress: bool = True, scene: str | Path | None = None,
              overrides: dict[str, Any] | None = None, output: str | None = None,
              manifest: str | Path | None = None,
              executor: Executor | None = None) -> dict[str, Any]:
    """Render the frames of the batch spec at ``spec_path`` that are not finished yet.

    ``scene`` replaces the spec's scene file; ``overrides`` (the render command's names, e.g.
    ``width``) are added to its ``[settings]``; ``output`` replaces its frame pattern (and the
    manifest then goes beside the frames, unless ``manifest`` is given). ``executor`` renders
    the frames with ``jobs`` workers (default :func:`run_local`: this process or local worker
    processes). Returns a summary (rendered, skipped, failed frame numbers, seconds, manifest
    path). Raises DofsplatError after the run if any frame failed (the manifest names them
    all)."""
    from tqdm import tqdm

    if jobs < 1:
        raise DofsplatError(f"--jobs must be >= 1 (got {jobs})")
    spec = load_spec(spec_path)
    if scene is not None:
        if not Path(scene).is_file():
            raise DofsplatError(f"{scene}: scene file not found")
        spec = dataclasses.replace(spec, scene_path=Path(scene))
    if overrides:
        spec = dataclasses.replace(spec, settings={**spec.settings, **overrides})
    if output is not None:
        check_output("--output", output)
        spec = dataclasses.replace(spec, output=output, manifest=default_manifest(output))
    if manifest is not None:
        spec = dataclasses.replace(spec, manifest=Path(manifest))
    todo, entries = plan(spec, force)
    _prepare_output_folders(spec, todo)
    _remove_stale_temporaries(spec.manifest, todo)
    failed: dict[int, str] = {}
    by_frame = {t.frame: t for t in todo}
    start = time.perf_counter()
    bar = tqdm(total=spec.frames, initial=len(entries), unit="frame", disable=not progress,
               desc=spec.path.stem, file=sys.stderr, dynamic_ncols=True)

    def finished(result: dict[str, Any]) -> None:
        frame = result["frame"]
        task = by_frame[frame]
        if "error" in result:
            failed[frame] = result["error"]
            entries.pop(frame, None)
            bar.set_postfix_str(f"frame {frame} failed", refresh=False)
        else:
            entries[frame] = {"frame": frame, "file": os.path.relpath(task.path,
                                                                      spec.manifest.parent),
                              "params": task.params, "digest": task.digest, **result}
            bar.set_postfix_str(f"{result['stats'].get('frame_ms', 0):.0f} ms/frame",
                                refresh=False)
        write_json_atomic(spec.manifest, _manifest(spec, entries, failed))
        bar.update(1)

    write_json_atomic(spec.manifest, _manifest(spec, entries, failed))
    try:
        if todo:
            with no_progress_bars():  # the frames' own bars would break the bar of frames
                (executor or run_local)(spec, todo, min(jobs, len(todo)), finished)
    finally:
        bar.close()
    summary = {"rendered": len(todo) - len(failed), "skipped": spec.frames - len(todo),
               "failed": sorted(failed), "seconds": time.perf_counter() - start,
               "manifest": str(spec.manifest), "frames": spec.frames}
    if failed:
        first = min(failed)
        raise DofsplatError(
            f"{spec.path}: {len(failed)} of {spec.frames} frames failed "
            f"({_frame_list(sorted(failed))}); first: frame {first}: {failed[first]}; the other "
            f"frames are kept, the manifest {spec.manifest} lists the errors; run again to "
            "retry the failed ones")
    return summary


def _frame_list(frames: list[int], limit: int = 8) -> str:
    text = ", ".join(str(f) for f in frames[:limit])
    return text + (f", ... ({len(frames) - limit} more)" if len(frames) > limit else "")


def run_local(spec: BatchSpec, todo: list[FrameTask], jobs: int, finished: Finished) -> None:
    """The default executor: this process for one job, else ``jobs`` worker processes."""
    if jobs == 1:
        _run_here(spec, todo, finished)
    else:
        _run_pool(spec, todo, jobs, finished)


def _run_here(spec: BatchSpec, todo: list[FrameTask], finished: Finished) -> None:
    state: dict[str, FrameRenderer] = {}

    def get() -> FrameRenderer:
        if "r" not in state:
            state["r"] = FrameRenderer(spec)
        return state["r"]

    for task in todo:
        result = attempt_frame(get, task)
        finished(result)
        if result.get("stage") == "load":  # the scene cannot load: every frame would fail
            fail_rest(result, todo[todo.index(task) + 1:], finished)
            return


def _run_pool(spec: BatchSpec, todo: list[FrameTask], jobs: int, finished: Finished) -> None:
    lp_threads = max(1, (os.cpu_count() or 1) // jobs)
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_worker_init,
                               initargs=(os.getpid(), spec, lp_threads))
    pending = {}
    try:
        pending = {pool.submit(_worker_frame, task): task for task in todo}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                task = pending.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool as err:
                    result = {"frame": task.frame, "stage": "crash",
                              "error": f"a worker process died while rendering ({err})"}
                except Exception as err:  # e.g. a result that could not be sent back
                    result = {"frame": task.frame, "error": one_line(err), "stage": "render"}
                finished(result)
                if result.get("stage") == "load":
                    for other in pending:
                        other.cancel()
                    fail_rest(result, list(pending.values()), finished)
                    pending = {}
                    break
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def describe(summary: dict[str, Any]) -> str:
    return (f"{summary['rendered']} frame(s) rendered, {summary['skipped']} already finished, "
            f"{summary['seconds']:.1f} s; manifest {summary['manifest']}")


__all__ = ["Executor", "Finished", "FrameRenderer", "FrameTask", "describe", "fail_rest", "plan",
           "run_batch", "run_local"]
