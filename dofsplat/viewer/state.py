"""What the panel (:mod:`dofsplat.viewer.panel`) knows of the viewer: the slider ranges
(:class:`Limits`) and :class:`PanelHost`, the state it shows and the actions it calls. The
panel draws for any object of that shape, so it never imports the window's code."""

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from dofsplat.scene import Scene

if TYPE_CHECKING:
    from dofsplat.viewer.frames import FrameSource


@dataclass(frozen=True)
class Limits:
    """Slider ranges, from the scene's extent as seen from its camera."""

    focus_min: float
    focus_max: float
    focus_home: float
    aperture_max: float

    @classmethod
    def of(cls, scene: Scene) -> "Limits":
        cam, lens = scene.camera, scene.lens
        lo, hi = scene.bounds()
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        eye = np.asarray(cam.position, np.float64)
        farthest = float(np.linalg.norm(corners - eye, axis=1).max())
        home = (lens.focus_distance if math.isfinite(lens.focus_distance)
                else float(np.linalg.norm(np.subtract(cam.look_at, cam.position))))
        focus_max = max(2.0 * farthest, 2.0 * home, 10.0 * cam.near)
        diagonal = float(np.linalg.norm(hi - lo))
        aperture_max = max(4.0 * lens.aperture_radius, 0.05 * diagonal, 1e-3)
        return cls(cam.near, focus_max, home, aperture_max)


def scene_focal_length(source: Path | None) -> float | None:
    """``lens.focal_length`` of the scene TOML, where it gives one."""
    if source is None or source.suffix.lower() != ".toml":
        return None
    try:
        value = tomllib.loads(Path(source).read_text(encoding="utf-8")).get("lens", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    value = value.get("focal_length") if isinstance(value, dict) else None
    return float(value) if isinstance(value, int | float) and value > 0 else None


class PanelHost(Protocol):
    """The viewer as the panel sees it (:class:`dofsplat.viewer.app.Viewer` is one)."""

    scene: Scene
    limits: Limits
    #: Focal length of the f-number slider, and the scene's own ``lens.focal_length`` if any.
    focal_length: float
    scene_focal_length: float | None
    stats: dict[str, object]
    frame_ms: float
    message: str
    vsync: bool
    #: What is rendered (its ``compare``, ``psnr``, ``interaction`` and ``target_ms``).
    frames: "FrameSource"
    overlay: str
    coc_scale_px: float
    peaking_px: float  # the sharpness threshold of focus peaking and the depth of field
    heat_map: bool
    heat_scale: float
    keyframes: list[Scene]

    @property
    def accumulating(self) -> bool: ...

    @property
    def accum_count(self) -> int: ...

    @property
    def accum_total(self) -> int: ...

    @property
    def gl_renderer(self) -> str: ...

    def apply(self, **changes) -> None: ...

    def depth_of_field(self) -> tuple[float, float]: ...

    def depth_map(self) -> np.ndarray | None: ...

    def set_overlay(self, name: str) -> None: ...

    def set_compare(self, on: bool) -> None: ...

    def save_comparison(self, prefix: str | Path | None = None) -> tuple[Path, Path] | None: ...

    def add_keyframe(self) -> int: ...

    def write_keyframes(self, path: str | Path | None = None) -> Path | None: ...

    def reset_camera(self) -> None: ...

    def set_vsync(self, on: bool) -> None: ...

    def save_image(self, path: str | Path | None = None, *, exr: bool = False) -> Path | None: ...

    def save_scene(self, path: str | Path | None = None) -> Path | None: ...
