"""What the viewer renders, and when: interaction frames while the user drags, the full image
when input stops, then (for ``accum``, or in the comparison mode) one lens-sample view a frame.

:class:`FrameSource` keeps the images: ``image`` is the full image of the scene's method (for
``accum`` the running average of the views so far), ``shown`` what the window shows now (an
interaction frame, or ``image``), and in the comparison mode ``fast`` (the fast method's full
image) beside ``truth`` (``accum``'s running average) with their PSNR. Each ``update`` renders at
most one thing, so input that arrives meanwhile is taken in by the next frame's events at once,
never queued frame by frame.

With method ``accum`` the lens-sample views are averaged in an order that spreads the first
samples over the lens: after all of them the image is the one ``render(method="accum")`` gives.
"""

import time
from dataclasses import dataclass

import numpy as np

from dofsplat.bench.metrics import psnr
from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.view import View
from dofsplat.viewer.interaction import (
    DEFAULT_TARGET_MS,
    LEVELS,
    LevelTimes,
    choose_level,
    fast_scene,
    level_scene,
)


def spread_order(points: np.ndarray) -> list[int]:
    """Greedy farthest-point order of lens points: every prefix covers the lens evenly."""
    n = len(points)
    if n == 0:
        return []
    order = [int(np.argmin(np.linalg.norm(points, axis=1)))]
    nearest = np.linalg.norm(points - points[order[0]], axis=1)
    for _ in range(n - 1):
        nearest[order] = -1.0
        i = int(np.argmax(nearest))
        order.append(i)
        nearest = np.minimum(nearest, np.linalg.norm(points - points[i], axis=1))
    return order


@dataclass
class Accumulation:
    """The lens-sample views of ``accum`` rendered so far, summed."""

    frames: list[View]
    order: list[int]
    count: int = 0
    layers: int = 0
    total: np.ndarray | None = None

    @classmethod
    def of(cls, renderer: Renderer, scene: Scene) -> "Accumulation":
        frames = renderer.views(scene, "accum", scene.render.samples)
        eyes = np.array([f.eye_local for f in frames])  # the eye moves across the lens
        return cls(frames, spread_order(eyes - eyes.mean(axis=0)))

    @property
    def done(self) -> bool:
        return self.count >= len(self.frames)

    def add_next(self, renderer: Renderer, scene: Scene) -> np.ndarray:
        """Render the next view, as Renderer.render(method="accum") renders each of them; the
        running average."""
        image, used = renderer.render_view(scene, self.frames[self.order[self.count]])
        view = image.astype(np.float64)
        self.total = view if self.total is None else self.total + view
        self.count += 1
        self.layers = max(self.layers, used)
        return (self.total / self.count).astype(np.float32)


def view_key(scene: Scene) -> tuple:
    return (scene.camera, scene.lens, scene.render)


class FrameSource:
    def __init__(self, renderer: Renderer) -> None:
        self.renderer = renderer
        self.target_ms = DEFAULT_TARGET_MS
        self.times = LevelTimes()
        self.compare = False
        self.image: np.ndarray | None = None
        self.shown: np.ndarray | None = None
        self.fast: np.ndarray | None = None
        self.truth: np.ndarray | None = None
        self.psnr: float | None = None
        self.stats: dict[str, object] = {}
        #: The last interaction frame: level, size, render time (ms); None after a full image.
        self.interaction: dict[str, object] | None = None
        self.renders = 0  # images rendered (interaction frames, full images, lens samples)
        self.accumulation: Accumulation | None = None
        self._full_key: tuple | None = None
        self._shown_key: tuple | None = None

    @property
    def shown_is_full(self) -> bool:
        return self.interaction is None

    def invalidate(self) -> None:
        """Render afresh next time: the scene's models changed (the keys hold only the view:
        camera, lens and render settings); the times measured were the old scene's."""
        self._full_key = self._shown_key = None
        self.times = LevelTimes()

    def needs_work(self, scene: Scene, moving: bool) -> bool:
        """Whether ``update`` would render anything."""
        key = (view_key(scene), self.compare)
        if moving and self.shown is not None:
            return self._shown_key not in (key, (key, "interaction"))
        acc = self.accumulation
        return key != self._full_key or (acc is not None and not acc.done)

    def update(self, scene: Scene, moving: bool, overhead_ms: float = 0.0) -> None:
        """Render what the frame needs (at most one image; ``renders`` counts them).
        ``moving``: the user is dragging (an interaction frame, unless there is no image yet);
        ``overhead_ms``: the frame's time besides rendering, taken off the target."""
        key = (view_key(scene), self.compare)
        if moving and self.shown is not None:
            if self._shown_key in (key, (key, "interaction")):
                return  # this view is shown already: no lens samples while input goes on
            self._interaction_frame(scene, overhead_ms)
            self._shown_key = (key, "interaction")
            self._full_key = None  # the full image is rendered again when input stops
            return
        if key != self._full_key:
            self._full_key = self._shown_key = key
            self.interaction = None
            self._full_image(scene)
            return
        acc = self.accumulation
        if acc is None or acc.done:
            return
        self._next_lens_sample(scene)

    # --- the three kinds of work ---------------------------------------------------------------
    def _interaction_frame(self, scene: Scene, overhead_ms: float) -> None:
        level = choose_level(self.times.medians(), self.target_ms - overhead_ms)
        reduced = level_scene(scene, LEVELS[level])
        start = time.perf_counter()
        if reduced.render.method == "postfilter":
            image = self.renderer.render(reduced)
        else:
            image, _ = self.renderer.render_view(reduced, self.renderer.views(reduced)[0])
        ms = 1e3 * (time.perf_counter() - start)
        self.times.add(level, ms)
        self.renders += 1
        self.shown = np.ascontiguousarray(image)
        self.interaction = {"level": level, "width": reduced.camera.width,
                            "height": reduced.camera.height, "ms": ms}

    def _full_image(self, scene: Scene) -> None:
        """The first image of a view that stopped changing: the fast image (and the start of
        the lens samples for ``accum`` and the comparison)."""
        self.accumulation = self.truth = self.psnr = None
        progressive = scene.render.method == "accum" and scene.lens.aperture_radius > 0.0
        if self.compare or not progressive:
            self.fast = self.renderer.render(fast_scene(scene))
            self.renders += 1
            self.stats = dict(self.renderer.stats)
            self.times.add(0, float(self.stats["frame_ms"]))
            self.image = self.shown = self.fast
        if self.compare or progressive:
            self.accumulation = Accumulation.of(self.renderer, scene)
        if not self.compare and progressive:
            self._next_lens_sample(scene)

    def _next_lens_sample(self, scene: Scene) -> None:
        acc = self.accumulation
        start = time.perf_counter()
        mean = acc.add_next(self.renderer, scene)
        ms = 1e3 * (time.perf_counter() - start)
        self.renders += 1
        if self.compare:
            self.truth = mean
            self.psnr = psnr(self.fast, self.truth)
            return
        self.image = self.shown = mean
        if acc.count == 1:  # what the samples share (max CoC over every surfel) is found once
            self.stats = self.renderer.render_stats(scene, "accum", acc.frames, ms, acc.layers)
        else:
            self.stats = {**self.stats, "frame_ms": ms, "layers": acc.layers}
        if acc.count == 1:  # an interaction frame renders one view (of "splat") too
            self.times.add(0, ms)
