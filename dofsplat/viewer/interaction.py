"""Interaction frames: while the user drags, the viewer renders a cheaper image, scaled up, so
that a frame stays under a target time; when input stops it renders the full image.

A software rasteriser (llvmpipe) is bound by the splats' fragments as much as by the pixel
count, so resolution alone does not reach the target: the ladder of :data:`LEVELS` also raises
the level-of-detail footprint and bias (coarser nodes: fewer, larger splats, where the blur
hides them) and peels fewer layers (the background behind a blurred edge is what goes first).
The choice of level is :func:`choose_level`, a pure function of the times measured so far.
"""

import dataclasses
import statistics
from collections import deque
from dataclasses import dataclass

from dofsplat.scene import Scene
from dofsplat.scene.overrides import apply_overrides

#: Default interaction-frame target, milliseconds (the panel's slider changes it).
DEFAULT_TARGET_MS = 100.0
#: Input that came this long ago (seconds) has stopped: the full image is rendered. A gesture
#: that ends by itself (a button, key or slider let go) ends at once; this is for the wheel and
#: for a drag held still (long enough to span the gaps between a wheel's notches).
SETTLE_S = 0.25
#: Measured times kept per level (their median is the level's time: one outlier does not move
#: it, two frames of a slower view do).
TIMES_KEPT = 3


@dataclass(frozen=True)
class Level:
    """One rung of the interaction ladder: image ``scale`` of the full size, ``layers``, the
    LOD footprint (px) and LOD bias (each None: the scene's own), and the level's cost as a
    fraction of the full image's, as ``tools/viewer_levels.py`` measures it on llvmpipe on the
    default scene (only used to guess the time of a level not measured yet)."""

    scale: float
    layers: int | None
    lod_footprint_px: float | None
    lod_bias: float | None
    nominal_cost: float


#: Finest first; level 0 is the full image. Each rung looks closer to the full image (PSNR of
#: the scaled-up frame, docs/viewer.md) than every cheaper one: the LOD bias goes up first
#: (more blur allowed where the lens blurs anyway), then the layers down to 2 and the size
#: down to a quarter, and only then coarser LOD nodes and a single layer.
LEVELS = (
    Level(1.0, None, None, None, 1.0),
    Level(0.5, None, None, 1.0, 0.15),
    Level(0.5, 2, None, 1.0, 0.09),
    Level(0.35, 2, None, 1.0, 0.052),
    Level(0.25, 2, None, 1.0, 0.034),
    Level(0.25, 2, 1.5, 1.0, 0.021),
    Level(0.25, 2, 3.0, 1.0, 0.011),
    Level(0.25, 1, 4.0, 1.0, 0.005),
)


def choose_level(times_ms: list[float | None], target_ms: float,
                 levels: tuple[Level, ...] = LEVELS) -> int:
    """The finest interaction level (index > 0 into ``levels``) whose time fits ``target_ms``.

    ``times_ms[i]`` is level i's measured time (None: not measured yet). An unmeasured level's
    time is guessed from the nearest measured one (of two as near, the coarser: an interaction
    frame's time says more about another's than the full image's does) by the ratio of their
    nominal costs (the full image, level 0, is measured before any drag); with nothing
    measured the finest interaction level is tried. Where none fits, the coarsest."""
    measured = [i for i, t in enumerate(times_ms) if t is not None]
    for i in range(1, len(levels)):
        if times_ms[i] is not None:
            estimate = times_ms[i]
        elif measured:
            k = min(measured, key=lambda m: (abs(m - i), -m))  # a tie: the coarser one
            estimate = times_ms[k] * levels[i].nominal_cost / levels[k].nominal_cost
        else:
            return 1
        if estimate <= target_ms:
            return i
    return len(levels) - 1


def fast_scene(scene: Scene) -> Scene:
    """The scene rendered by the fast method: its own, or "splat" in place of "accum"."""
    if scene.render.method != "accum":
        return scene
    return dataclasses.replace(scene, render=dataclasses.replace(scene.render, method="splat"))


def level_scene(scene: Scene, level: Level) -> Scene:
    """``scene`` as an interaction frame at ``level`` renders it: the camera's size scaled
    (at least 1 px), the level's layers, LOD footprint and bias (never finer than the scene's
    own), and method "splat" in place of
    "accum" (the fast image of the same lens; "postfilter" stays: it is cheap already)."""
    cam = scene.camera
    width = max(1, round(cam.width * level.scale))
    height = max(1, round(cam.height * level.scale))
    changes: dict[str, object] = {"width": width, "height": height}
    if level.lod_footprint_px is not None:
        changes["lod_footprint_px"] = max(level.lod_footprint_px, scene.render.lod_footprint_px)
    if level.lod_bias is not None:
        changes["lod_bias"] = max(level.lod_bias, scene.render.lod_bias)
    if level.layers is not None and (scene.render.layers is None
                                     or level.layers < scene.render.layers):
        changes["layers"] = level.layers
    return apply_overrides(fast_scene(scene), **changes)


class LevelTimes:
    """The recent measured times of each level (median of the last :data:`TIMES_KEPT`)."""

    def __init__(self, count: int = len(LEVELS)) -> None:
        self._times = [deque(maxlen=TIMES_KEPT) for _ in range(count)]

    def add(self, level: int, ms: float) -> None:
        self._times[level].append(ms)

    def medians(self) -> list[float | None]:
        return [statistics.median(t) if t else None for t in self._times]
