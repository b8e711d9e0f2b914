"""Batch frames on a Ray cluster: ``dofsplat batch SPEC.toml --executor ray [--address ADDR]``.

For a sequence that outgrows one machine. Planning, skipping finished frames, the manifest and
the progress bar are :mod:`dofsplat.batch.run`'s, as for local workers; this module only renders
the frames still to do and hands each result to run's ``finished`` callback.

- **Workers** are Ray actors (:class:`FrameWorker`), each with its own headless GL context. An
  actor loads the scene at its first frame and keeps it (its LOD hierarchy and the buffers
  uploaded to GL with it) for every later frame. Where the cluster has GPUs each actor declares
  a share of one (``num_gpus``); elsewhere it declares CPUs and gives llvmpipe that many threads.
- **Output** never depends on a shared folder: a worker sends the image back and the driver
  writes it, atomically, into its own output folder.
- **Inputs** reach workers by path (``ship_scene="path"``: the folder is shared, mounted at the
  same path on every node) or through Ray's object store (``"object-store"``: the driver reads
  the scene file, the model files it names and the files those name in turn, and a worker
  writes them to a temporary folder to load the scene and deletes them;
  :mod:`dofsplat.batch.scene_files`).
- **Lost workers**: a frame whose worker died (or whose result was lost with its node) is
  rendered again, at most ``retries`` times; the worker is replaced by a new actor, at most
  ``retries`` times per worker. A frame out of tries, or left when no worker is, is reported
  failed, and the others are kept. A frame that fails by itself (a GL error, an unwritable
  file) is not retried: it would fail again.

Ray is imported only here, and only once a RayExecutor is made: the rest of dofsplat, and
this module's import, work without it.
"""

import dataclasses
import logging
import math
import os
import re
import socket
import tempfile
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dofsplat.batch import RAY_RETRIES, SHIP_MODES
from dofsplat.batch.run import (
    Finished,
    FrameRenderer,
    FrameTask,
    attempt_frame,
    fail_rest,
    one_line,
)
from dofsplat.batch.scene_files import SceneFiles, collect_scene_files, load_scene_files
from dofsplat.batch.spec import BatchSpec
from dofsplat.errors import DofsplatError

#: Frames queued on each worker at once: it starts the next frame while the driver receives and
#: writes the last one, instead of waiting a round trip for it.
IN_FLIGHT_PER_WORKER = 2
#: How long (s) to wait for a cluster's address to answer before saying it does not.
CONNECT_TIMEOUT_S = 5.0
_ADDRESS = re.compile(r"(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):(?P<port>\d{1,5})")


# --- the worker --------------------------------------------------------------------------------


class FrameWorker:
    """A Ray actor's state: a GL context and the scene, loaded at the first frame and kept for
    the actor's life. Ray wraps the class when a run starts (``ray.remote``), so importing
    this module needs no Ray."""

    def __init__(self, spec: BatchSpec, shipped: SceneFiles | None,
                 lp_threads: int | None) -> None:
        import ray

        if lp_threads and "LP_NUM_THREADS" not in os.environ:  # before the GL context opens
            os.environ["LP_NUM_THREADS"] = str(lp_threads)
        self.spec = spec
        self.shipped = shipped
        self.renderer: FrameRenderer | None = None
        self.info = {"host": socket.gethostname(), "node_ip": ray.util.get_node_ip_address(),
                     "actor_id": ray.get_runtime_context().get_actor_id()}

    def ready(self) -> dict[str, Any]:
        """Answers once the actor runs: only then does the driver queue frames on it."""
        return self.info

    def render(self, task: FrameTask) -> dict[str, Any]:
        """The frame's result with its image, or its one-line error."""
        return {**attempt_frame(self._renderer, task, FrameRenderer.draw), "worker": self.info}

    def _renderer(self) -> FrameRenderer:
        if self.renderer is None:
            scene = None
            if self.shipped is not None:
                with tempfile.TemporaryDirectory(prefix="dofsplat-scene-") as folder:
                    scene = load_scene_files(self.shipped, Path(folder))
            elif not self.spec.scene_path.is_file():
                raise DofsplatError(f"{self.spec.scene_path}: not found on {self.info['host']}"
                                    " (a folder not shared with that node: --ship-scene "
                                    "object-store sends the files)")
            self.renderer = FrameRenderer(self.spec, scene)
        return self.renderer


# --- the executor ------------------------------------------------------------------------------


@dataclass(frozen=True)
class RayExecutor:
    """Renders a batch's frames on a Ray cluster (an :data:`dofsplat.batch.run.Executor`).

    ``address``: a running cluster to join (``auto``, or the head's ``HOST:PORT``);
    None starts a local cluster for the run and stops it after. In a process that has called
    ``ray.init`` already, that connection is used and left open. ``retries``: how often a
    frame is given to a worker again after its worker was lost (and how often each worker is
    replaced). ``ship_scene``: how workers get the scene's files (see the module docstring).
    The arguments are checked, and Ray looked for, when the executor is made: before any
    frame is planned."""

    address: str | None = None
    retries: int = RAY_RETRIES
    ship_scene: str = SHIP_MODES[0]

    def __post_init__(self) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise DofsplatError("--executor ray needs Ray: pip install 'dofsplat[cluster]'") \
                from None
        if self.address is not None and self.address != "auto":
            match = _ADDRESS.fullmatch(self.address)
            if match is None or not 0 < int(match["port"]) < 65536:
                raise DofsplatError(f"--address must be auto or HOST:PORT (got {self.address!r})")
        if self.retries < 0:
            raise DofsplatError(f"--retries must be >= 0 (got {self.retries})")
        if self.ship_scene not in SHIP_MODES:
            raise DofsplatError(f"--ship-scene must be one of {', '.join(SHIP_MODES)} "
                                f"(got {self.ship_scene!r})")

    def __call__(self, spec: BatchSpec, todo: list[FrameTask], jobs: int,
                 finished: Finished) -> None:
        import ray

        # By path, a worker's own working folder must not matter: the scene by absolute path.
        spec = dataclasses.replace(spec, scene_path=spec.scene_path.absolute())
        shipped = collect_scene_files(spec.scene_path) \
            if self.ship_scene == "object-store" else None
        connected = self._connect(ray, jobs)
        try:
            shipped_ref = None if shipped is None else ray.put(shipped)
            options, lp_threads = _worker_resources(ray, jobs)
            actor_class = ray.remote(FrameWorker).options(
                **options, max_restarts=0, max_task_retries=0)

            def make_worker() -> Any:
                return actor_class.remote(spec, shipped_ref, lp_threads)

            _Schedule(ray, make_worker, jobs, self.retries, finished).run(todo)
        finally:
            if connected:  # a cluster started here stops; one joined is left running
                ray.shutdown()

    def _connect(self, ray: Any, jobs: int) -> bool:
        """Join the cluster, or start one here; False if this process was connected already
        (then the connection is its owner's to close)."""
        quiet = {"log_to_driver": False, "logging_level": logging.ERROR}
        if ray.is_initialized():
            return False
        if self.address is None:
            # A throwaway local cluster reports nothing to Ray's usage server (unless the
            # user's environment says otherwise).
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(address="local", num_cpus=max(jobs, os.cpu_count() or 1),
                     include_dashboard=False, **quiet)
            return True
        if self.address != "auto":  # Ray itself retries an unreachable address for minutes
            match = _ADDRESS.fullmatch(self.address)
            try:
                socket.create_connection((match["host"].strip("[]"), int(match["port"])),
                                         timeout=CONNECT_TIMEOUT_S).close()
            except OSError as err:
                raise DofsplatError(f"--address {self.address}: no Ray cluster answers there "
                                    f"({err.strerror or err})") from None
        try:
            ray.init(address=self.address, **quiet)
        except (ConnectionError, RuntimeError, ValueError) as err:
            # Ray sends the token of a cluster with token authentication (the default for
            # `ray start`) to an address given by name only when told to.
            hint = "" if os.environ.get("RAY_AUTH_MODE") else \
                "; if the cluster uses token authentication, set RAY_AUTH_MODE=token"
            raise DofsplatError(f"--address {self.address}: cannot join a Ray cluster there "
                                f"({err}{hint})") from None
        return True


def _worker_resources(ray: Any, jobs: int) -> tuple[dict[str, float], int | None]:
    """What each of ``jobs`` actors declares, and the llvmpipe threads of a CPU worker.

    With GPUs in the cluster: one GPU each, or an equal share where there are more workers
    than GPUs (1/k, so that k fit on each), and one CPU. Without: the largest whole number
    of CPUs each that still lets every worker find a node (at least 1), which is also its
    llvmpipe thread count (as ``--jobs`` gives each local worker cores / N)."""
    gpus = ray.cluster_resources().get("GPU", 0)
    if gpus >= 1:
        return {"num_cpus": 1, "num_gpus": 1 / math.ceil(jobs / gpus)}, None
    nodes = [node["Resources"].get("CPU", 0) for node in ray.nodes() if node["Alive"]]
    share = max(1, int(sum(nodes)) // jobs)
    while share > 1 and sum(int(cpus // share) for cpus in nodes) < jobs:
        share -= 1
    return {"num_cpus": share}, share


@dataclass
class _Slot:
    """One worker place: its current actor (None once out of replacements), the ``ready``
    call not yet answered (None once it has), and the frames queued on it."""

    actor: Any
    ready: Any
    replaced: int = 0
    tasks: dict[Any, FrameTask] = field(default_factory=dict)


class _Schedule:
    """Feeds frames to the workers, collects their results, retries lost workers' frames."""

    def __init__(self, ray: Any, make_worker: Callable[[], Any], jobs: int, retries: int,
                 finished: Finished) -> None:
        self.ray = ray
        self.make_worker = make_worker
        self.retries = retries
        self.finished = finished
        self.slots = [self._start(_Slot(None, None)) for _ in range(jobs)]
        self.queue: deque[FrameTask] = deque()
        self.tries: dict[int, int] = {}
        self.last_loss = ""

    def run(self, todo: list[FrameTask]) -> None:
        self.queue.extend(todo)
        try:
            while self._feed():
                [ref], _ = self.ray.wait(self._pending(), num_returns=1)
                slot = next(s for s in self.slots if ref == s.ready or ref in s.tasks)
                if ref == slot.ready:
                    self._answered(slot, ref)
                elif not self._result(slot, ref):
                    return
        finally:
            for slot in self.slots:
                if slot.actor is not None:
                    self.ray.kill(slot.actor)

    def _start(self, slot: _Slot) -> _Slot:
        slot.actor = self.make_worker()
        slot.ready = slot.actor.ready.remote()
        return slot

    def _pending(self) -> list[Any]:
        return [ref for slot in self.slots
                for ref in ([slot.ready] if slot.ready is not None else [*slot.tasks])]

    def _feed(self) -> bool:
        """Queue frames on the workers that answered; False when nothing is left to wait
        for (every frame reported, or no worker left for the frames still queued)."""
        for slot in self.slots:
            if slot.actor is not None and slot.ready is None:
                while self.queue and len(slot.tasks) < IN_FLIGHT_PER_WORKER:
                    task = self.queue.popleft()
                    slot.tasks[slot.actor.render.remote(task)] = task
        if self.queue and all(slot.actor is None for slot in self.slots):
            fail_rest({"stage": "lost", "error": f"no Ray worker left ({self.last_loss})"},
                      list(self.queue), self.finished)
            self.queue.clear()
        return bool(self._pending())

    def _answered(self, slot: _Slot, ref: Any) -> None:
        try:
            self.ray.get(ref)
            slot.ready = None
        except self.ray.exceptions.RayError as err:  # it could not start (or died at once)
            self._lost(slot, err)

    def _result(self, slot: _Slot, ref: Any) -> bool:
        """Report one frame's result; False when the run must stop (the scene cannot load)."""
        from dofsplat.image_io import write_image

        task = slot.tasks[ref]
        try:
            result = self.ray.get(ref)
        except self.ray.exceptions.RayTaskError as err:  # e.g. a result that cannot be sent
            result = {"frame": task.frame, "error": _ray_error(err, True), "stage": "render"}
        except self.ray.exceptions.RayError as err:  # the worker died, or its node
            self._lost(slot, err)
            return True
        del slot.tasks[ref]
        if "image" in result:
            try:
                write_image(task.path, result.pop("image"))
            except Exception as err:
                result = {"frame": task.frame, "error": one_line(err), "stage": "write"}
        if self.tries.get(task.frame):
            result["attempts"] = self.tries[task.frame] + 1
        self.finished(result)
        if result.get("stage") == "load":  # every frame would fail the same way
            rest = [*self.queue, *(t for s in self.slots for t in s.tasks.values())]
            fail_rest(result, sorted(rest, key=lambda t: t.frame), self.finished)
            return False
        return True

    def _lost(self, slot: _Slot, err: Exception) -> None:
        """A worker is gone: its frames go back to the queue (those with tries left) and a
        new actor takes its place (while it has replacements left)."""
        failed_to_start = getattr(err, "actor_init_failed", False)
        self.last_loss = f"last lost: {_ray_error(err, failed_to_start)}"
        for task in sorted(slot.tasks.values(), key=lambda t: t.frame, reverse=True):
            self.tries[task.frame] = tries = self.tries.get(task.frame, 0) + 1
            if tries <= self.retries:
                self.queue.appendleft(task)
            else:
                self.finished({"frame": task.frame, "stage": "lost",
                               "error": f"its Ray worker was lost (tries: {tries}); "
                                        f"{self.last_loss}"})
        slot.tasks.clear()
        self.ray.kill(slot.actor)  # it may linger, unreachable: it must not come back
        slot.actor = slot.ready = None
        if slot.replaced < self.retries:
            slot.replaced += 1
            self._start(slot)


def _ray_error(err: Exception, raised: bool) -> str:
    """A Ray error in one short line. Ray's messages run to many: where the error was
    ``raised`` in the worker (a task's exception, an actor that failed to start: e.g. no
    dofsplat on that node) the last line names it; otherwise the first says what happened."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()] or [""]
    return (lines[-1] if raised else f"{type(err).__name__}: {lines[0]}").rstrip(".")


__all__ = ["SHIP_MODES", "FrameWorker", "RayExecutor", "SceneFiles", "collect_scene_files",
           "load_scene_files"]
