"""The viewer's file actions, as a part of :class:`dofsplat.viewer.app.Viewer`: saving the
image, the scene, the comparison's two images and the keyframes as a batch spec; opening a
file (dropped on the window). Each reports in ``message`` (one line) and never raises for a
bad file or path, so the viewer keeps running."""

from pathlib import Path
from typing import TYPE_CHECKING, Any

import glfw
import numpy as np

from dofsplat.errors import DofsplatError
from dofsplat.image_io import write_image
from dofsplat.scene import Scene
from dofsplat.viewer.keyframes import FRAMES_BETWEEN, differing_settings, write_spec
from dofsplat.viewer.opening import open_file
from dofsplat.viewer.overlays import OVERLAYS


class Actions:
    """Saving and opening files (the Viewer provides the state declared below)."""

    save_prefix: str
    message: str
    source: Path | None
    window: Any
    frames: Any  # the FrameSource
    keyframes: list[Scene]
    keyframe_images: list[np.ndarray | None]  # None: a keyframe read from a spec
    overlay: str
    show_panel: bool

    if TYPE_CHECKING:  # provided by the Viewer
        def view_scene(self) -> Scene: ...
        def set_scene(self, scene: Scene, source: Path | None) -> None: ...
        @property
        def source_name(self) -> str: ...
        @property
        def panel_width_px(self) -> int: ...
        def _scale(self) -> tuple[float, float]: ...

    def _next_path(self, suffix: str) -> Path:
        n = 1
        while Path(f"{self.save_prefix}-{n:03d}{suffix}").exists():
            n += 1
        return Path(f"{self.save_prefix}-{n:03d}{suffix}")

    def full_image(self) -> np.ndarray | None:
        """The full image of the current view (rendered now where the window shows an
        interaction frame or an earlier view); for ``accum`` the average of the lens samples
        so far."""
        self.frames.update(self.view_scene(), moving=False)
        return self.frames.image

    def save_image(self, path: str | Path | None = None, *, exr: bool = False) -> Path | None:
        """Write the rendered image (no panel): PNG sRGB 8-bit, or EXR linear RGBA."""
        image = self.full_image()
        if image is None:
            return None
        path = Path(path) if path is not None else self._next_path(".exr" if exr else ".png")
        return self._write(path, image)

    def _write(self, path: Path, image: np.ndarray) -> Path | None:
        try:
            write_image(path, image)
        except DofsplatError as err:
            self.message = str(err)
            return None
        self.message = f"wrote {path}"
        return path

    def save_comparison(self, prefix: str | Path | None = None) -> tuple[Path, Path] | None:
        """Write the comparison's fast and ``accum`` images as ``PREFIX-fast.exr`` and
        ``PREFIX-accum.exr`` (linear: their PSNR is the panel's)."""
        frames = self.frames
        if not frames.compare or frames.truth is None:
            self.message = "the comparison has no accum sample yet (C starts it)"
            return None
        if prefix is None:
            prefix = str(self._next_path("-fast.exr")).removesuffix("-fast.exr")
        stem = str(prefix)
        fast = self._write(Path(f"{stem}-fast.exr"), frames.fast)
        truth = self._write(Path(f"{stem}-accum.exr"), frames.truth) if fast else None
        if truth is None:
            return None
        self.message = f"wrote {fast} and {truth} (PSNR {frames.psnr:.2f} dB)"
        return fast, truth

    def save_scene(self, path: str | Path | None = None) -> Path | None:
        """Write the current camera, lens and render settings (with the source's lights and
        models) as a scene TOML that ``load_scene`` reads back to the same view."""
        from dofsplat.viewer.toml_writer import write_scene_toml

        if self.source is None:
            self.message = "the scene has no file to copy its models from"
            return None
        path = Path(path) if path is not None else self._next_path(".toml")
        try:
            write_scene_toml(path, self.view_scene(), self.source)
        except DofsplatError as err:
            self.message = str(err)
            return None
        self.message = f"wrote {path}"
        return path

    # --- overlays and the comparison ---------------------------------------------------------
    def set_overlay(self, name: str) -> None:
        if name not in OVERLAYS:
            raise DofsplatError(f"overlay must be one of {', '.join(OVERLAYS)} (got {name!r})")
        self.overlay = name

    def next_overlay(self) -> None:
        self.overlay = OVERLAYS[(OVERLAYS.index(self.overlay) + 1) % len(OVERLAYS)]

    def set_compare(self, on: bool) -> None:
        """The comparison mode: the fast image against ``accum`` converging behind it."""
        self.frames.compare = bool(on)

    # --- keyframes ---------------------------------------------------------------------------
    def set_keyframes(self, keyframes: list[Scene]) -> None:
        """Take the keyframes of a batch spec (their images are the batch's to render)."""
        self.keyframes = list(keyframes)
        self.keyframe_images = [None] * len(self.keyframes)

    def add_keyframe(self) -> int:
        """Add the current view (camera, lens, settings) as a keyframe, with its full image;
        returns the keyframe count."""
        image = self.full_image()
        self.keyframes.append(self.view_scene())
        self.keyframe_images.append(None if image is None else image.copy())
        differing = differing_settings(self.keyframes)
        self.message = f"keyframe {len(self.keyframes)} added" + (
            f"; a spec fixes {', '.join(differing)} as keyframe 1 has them" if differing else "")
        return len(self.keyframes)

    def write_keyframes(self, path: str | Path | None = None, *,
                        frames_between: int = FRAMES_BETWEEN) -> Path | None:
        """Write the keyframes as a ``dofsplat batch`` spec with its scene file beside it,
        ``frames_between`` frames from one keyframe to the next."""
        if not self.keyframes:
            self.message = "no keyframes yet: K adds the current view"
            return None
        if self.source is None:
            self.message = "the scene has no file to copy its models from"
            return None
        path = Path(path) if path is not None else self._next_path("-shots.toml")
        try:
            spec, scene = write_spec(path, self.keyframes, self.source, frames_between)
        except DofsplatError as err:
            self.message = str(err)
            return None
        self.message = f"wrote {spec} ({len(self.keyframes)} keyframes) and {scene.name}"
        return spec

    # --- opening files -----------------------------------------------------------------------
    def open_path(self, path: str | Path) -> bool:
        """Show a scene, batch spec or model file in place of the current scene; a bad file
        leaves everything as it was and says why in one line."""
        try:
            opened = open_file(path, self.view_scene())
        except DofsplatError as err:
            self.message = " ".join(str(err).split())
            return False
        except Exception as err:  # a damaged file may break a reader in any way: the viewer
            # keeps running and says so in one line
            self.message = " ".join(f"{path}: cannot open ({type(err).__name__}: {err})".split())
            return False
        self.set_scene(opened.scene, opened.source)
        self.set_keyframes(opened.keyframes)
        self.frames.invalidate()
        camera = opened.scene.camera
        sx, sy = self._scale()  # the image's size is in framebuffer pixels
        glfw.set_window_size(self.window, round((camera.width + self.panel_width_px) / sx),
                             round(camera.height / sy))
        glfw.set_window_title(self.window, f"dofsplat view - {self.source_name}")
        kind = f"batch spec, keyframe 1 of {len(self.keyframes)}" if self.keyframes else "opened"
        self.message = f"{Path(path).name}: {kind}"
        return True

    def on_drop(self, window, paths: list[str]) -> None:
        """glfw's drop callback: open the first file dropped."""
        if paths:
            self.open_path(paths[0])
