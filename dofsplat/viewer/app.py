"""The viewer window: a glfw window (GL 4.3 core, :mod:`dofsplat.viewer.window`) whose context
the ``Renderer`` renders on, the image drawn beside a Dear ImGui panel
(:mod:`dofsplat.viewer.panel`, which sees the viewer as a
:class:`~dofsplat.viewer.state.PanelHost`), the input handlers (:mod:`dofsplat.viewer.input`)
and the actions that save and open files (:mod:`dofsplat.viewer.actions`). ``step`` runs one
frame (events, render what is needed, draw, swap) and can read the window back.

What is rendered when is :class:`~dofsplat.viewer.frames.FrameSource`'s: interaction frames
while the user drags (``moving``: input in the last ``SETTLE_S``), the full image once input
stops, then lens samples. What is shown is that image, or the comparison of the fast image
with ``accum``'s, with an overlay (:mod:`dofsplat.viewer.overlays`) over it.
"""

import dataclasses
import math
import time
from pathlib import Path

import glfw
import moderngl
import numpy as np

from dofsplat.constants import MAX_LAYERS
from dofsplat.errors import DofsplatError
from dofsplat.gl.renderer import Renderer
from dofsplat.scene import Scene
from dofsplat.scene.overrides import apply_overrides
from dofsplat.viewer import overlays
from dofsplat.viewer.actions import Actions
from dofsplat.viewer.controls import OrbitCamera
from dofsplat.viewer.depth import DepthCache, depth_near
from dofsplat.viewer.display import ImageDisplay, read_window
from dofsplat.viewer.focus import depth_of_field as thin_lens_depth_of_field
from dofsplat.viewer.focus import signed_coc_px
from dofsplat.viewer.frames import FrameSource
from dofsplat.viewer.input import FLY_KEYS, MAX_FLY_STEP_S, InputHandlers
from dofsplat.viewer.interaction import SETTLE_S
from dofsplat.viewer.state import Limits, scene_focal_length
from dofsplat.viewer.window import GL_VERSION, check_display, import_ui, open_window

#: Window colour around the image (behind the panel), sRGB.
CLEAR_COLOR = (0.1, 0.1, 0.11)
#: Defaults of the focus overlays and the heat map (the panel's sliders change them).
DEFAULT_COC_SCALE_PX = 16.0
DEFAULT_PEAKING_PX = 1.0
DEFAULT_HEAT_SCALE = 0.1


class Viewer(InputHandlers, Actions):
    """One viewer window on ``scene``. ``source`` is the scene's TOML (for writing it back with
    its models); ``save_prefix`` names the files the keys save."""

    def __init__(self, scene: Scene, *, source: Path | None = None, vsync: bool = True,
                 show_panel: bool = True, save_prefix: str = "dofsplat-view") -> None:
        check_display()
        imgui, glfw_renderer = import_ui()
        from dofsplat.viewer import panel  # imports imgui-bundle

        self._imgui, self._panel = imgui, panel
        self.show_panel = show_panel
        self.save_prefix = save_prefix
        self.message = ""
        self.frame_ms = 0.0
        self.overlay = "none"
        self.coc_scale_px = DEFAULT_COC_SCALE_PX
        self.peaking_px = DEFAULT_PEAKING_PX
        self.heat_map = False
        self.heat_scale = DEFAULT_HEAT_SCALE
        self.keyframes: list[Scene] = []
        self.keyframe_images: list[np.ndarray | None] = []
        self.depths = DepthCache()
        self._touched = -math.inf
        self._panel_held = False
        self._render_ms = 0.0
        self._display_key: tuple | None = None
        self._last_step = time.perf_counter()
        self.set_scene(scene, Path(source) if source is not None else scene.path)

        self.window = open_window(scene.camera.width + panel.PANEL_WIDTH * show_panel,
                                   scene.camera.height, f"dofsplat view - {self.source_name}")
        try:
            try:
                self.ctx = moderngl.create_context(require=GL_VERSION[0] * 100
                                                   + GL_VERSION[1] * 10)
            except Exception as err:  # moderngl raises plain Exceptions
                raise DofsplatError(f"cannot use the window's OpenGL context: {err}") from None
            self.renderer = Renderer(self.ctx)
            self.ctx.error  # noqa: B018  (reading clears errors that ctx.info's queries left)
            self.frames = FrameSource(self.renderer)
            self.display = ImageDisplay(self.ctx)
            imgui.create_context()
            self.io = imgui.get_io()
            self.io.set_ini_filename(None)  # no imgui.ini in the working folder
            imgui.style_colors_dark()
            self.impl = glfw_renderer(self.window, attach_callbacks=False)
        except BaseException:
            glfw.destroy_window(self.window)
            glfw.terminate()
            raise
        self.attach_input()
        self.vsync = vsync
        glfw.swap_interval(1 if vsync else 0)

    # --- the scene as shown ------------------------------------------------------------------
    def set_scene(self, scene: Scene, source: Path | None) -> None:
        """Show ``scene`` (its models from ``source``) from its own camera."""
        self.source = source
        self.scene = scene
        self.limits = Limits.of(scene)
        self.scene_focal_length = scene_focal_length(source)
        self.focal_length = self._panel.focal_length(scene.camera.fov_y,
                                                     self.scene_focal_length)
        self.controls = OrbitCamera(scene.camera)

    @property
    def source_name(self) -> str:
        return self.source.name if self.source is not None else "scene"

    def apply(self, **changes) -> None:
        """Change lens or render settings (the panel's sliders call this): the overrides of
        ``apply_overrides``, validated as a scene file is; ``layers=None`` is automatic."""
        layers = changes.pop("layers", ...)
        scene = apply_overrides(self.scene, **changes)
        if layers is not ...:
            if layers is not None and not (isinstance(layers, int) and 1 <= layers <= MAX_LAYERS):
                raise DofsplatError(f"override: 'layers' must be 1..{MAX_LAYERS} or None "
                                    f"(got {layers!r})")
            scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render,
                                                                          layers=layers))
        self.scene = scene

    @property
    def panel_width_px(self) -> int:
        """The panel's width in framebuffer pixels (0 while hidden)."""
        if not self.show_panel:
            return 0
        return round(self._panel.PANEL_WIDTH * self._scale()[0])

    def _scale(self) -> tuple[float, float]:
        ww, wh = glfw.get_window_size(self.window)
        fw, fh = glfw.get_framebuffer_size(self.window)
        return (fw / ww if ww else 1.0), (fh / wh if wh else 1.0)

    @property
    def image_size(self) -> tuple[int, int]:
        """The rendered image's size: the window's framebuffer beside the panel."""
        fw, fh = glfw.get_framebuffer_size(self.window)
        return max(fw - self.panel_width_px, 1), max(fh, 1)

    def camera(self):
        return self.controls.camera(*self.image_size)

    def view_scene(self) -> Scene:
        """The scene exactly as the viewer renders it now."""
        return dataclasses.replace(self.scene, camera=self.camera())

    @property
    def gl_renderer(self) -> str:
        return self.renderer.gl_renderer

    # --- what FrameSource holds, for the panel and the tests ---------------------------------
    @property
    def image(self) -> np.ndarray | None:
        return self.frames.image

    @property
    def stats(self) -> dict[str, object]:
        return self.frames.stats

    @property
    def accumulating(self) -> bool:
        return self.frames.accumulation is not None

    @property
    def accum_count(self) -> int:
        return self.frames.accumulation.count if self.accumulating else 0

    @property
    def accum_total(self) -> int:
        return len(self.frames.accumulation.frames) if self.accumulating else 0

    @property
    def moving(self) -> bool:
        """The user is moving the view: input came in the last ``SETTLE_S`` and the gesture
        has not ended (a released button, key or slider ends it at once)."""
        return time.perf_counter() - self._touched < SETTLE_S

    def touch(self) -> None:
        """Input that moves the view arrived (the handlers call this)."""
        self._touched = time.perf_counter()

    def release(self) -> None:
        """The gesture ended (button, fly key or slider let go): the full image is due now."""
        self._touched = -math.inf

    def depth_of_field(self) -> tuple[float, float]:
        """Near and far limits of acceptable sharpness for the peaking threshold (px)."""
        scene = self.view_scene()
        return thin_lens_depth_of_field(scene.camera, scene.lens, self.peaking_px)

    def depth_map(self) -> np.ndarray | None:
        """The view depth of each pixel of the current view (NaN: no surface), or None until
        it has been rendered (it is once the view holds still with an overlay on, or on a
        click to focus)."""
        return self.depths.cached(self.view_scene())

    def coc_map(self, scene: Scene | None = None) -> np.ndarray | None:
        """The signed CoC (px) of each pixel of ``scene`` (default: the current view; see
        ``depth_map``)."""
        scene = scene or self.view_scene()
        depth = self.depths.cached(scene)
        return None if depth is None else signed_coc_px(depth, scene.camera, scene.lens)

    # --- rendering and showing ---------------------------------------------------------------
    def _render(self, scene: Scene) -> None:
        moving = self.moving
        # The last frame's time besides rendering (overlays, upload, panel, swap).
        overhead = max(self.frame_ms - self._render_ms, 0.0)
        start = time.perf_counter()
        self.frames.update(scene, moving, overhead)
        self._render_ms = 1e3 * (time.perf_counter() - start)
        if self.overlay != "none" and not moving and self.frames.shown_is_full:
            self.depths.get(self.renderer, scene)  # once per view: the overlays' depth map
        # Anything rendered since the last upload counts, a save's render between frames too.
        key = (self.frames.renders, self.overlay, self.coc_scale_px, self.peaking_px, self.heat_map,
               self.heat_scale, scene.lens, self.depths.cached(scene) is not None)
        if key != self._display_key:
            self._display_key = key
            self.display.upload(self.composed(scene))

    def composed(self, scene: Scene) -> np.ndarray:
        """The picture the window shows: the comparison (split screen or heat map) once its
        truth has a sample, else the frame shown; the overlay over it where the view's depth
        map is at hand (an interaction frame is scaled up to the full size for it)."""
        frames = self.frames
        shown = frames.shown
        if frames.compare and frames.truth is not None and frames.shown_is_full:
            if self.heat_map:
                rgb = overlays.heat_colours(overlays.difference(frames.fast, frames.truth),
                                            self.heat_scale)
            else:
                rgb = overlays.split(frames.fast[..., :3], frames.truth[..., :3],
                                     frames.fast.shape[1] // 2)
            shown = overlays.with_alpha(rgb)
        coc = self.coc_map(scene) if self.overlay != "none" else None
        if coc is None:
            return shown
        if self.overlay == "coc":
            return overlays.with_alpha(overlays.coc_colours(coc, self.coc_scale_px))
        if shown.shape[:2] != coc.shape:
            shown = overlays.upscaled(shown, (coc.shape[1], coc.shape[0]))
        return overlays.with_alpha(overlays.peaking(shown, coc, self.peaking_px))

    def _idle_for(self) -> float | None:
        """Seconds to wait for input before the next frame (None: render now)."""
        if self._held & FLY_KEYS.keys():
            return None
        if self.frames.needs_work(self.view_scene(), self.moving):
            return None
        if self.moving:  # the full image is due once input has stopped for SETTLE_S
            return max(SETTLE_S - (time.perf_counter() - self._touched), 0.0) + 1e-3
        return 0.5

    # --- one frame ---------------------------------------------------------------------------
    def step(self, *, capture: bool = False, wait: bool = False) -> np.ndarray | None:
        """One frame: events, WASD motion, render if needed, image and panel, swap. With
        ``capture`` the window (panel included) is returned as (H, W, 3) uint8 sRGB. ``frame_ms``
        is its time from the events on (not the wait for them, with ``wait``)."""
        imgui = self._imgui
        glfw.make_context_current(self.window)
        idle = self._idle_for() if wait else None
        if idle:
            glfw.wait_events_timeout(idle)
        else:
            glfw.poll_events()
        # The frame's own time starts after the wait for input (its events are handled in it),
        # so that the target of the next interaction frame is not charged for idling.
        start = now = time.perf_counter()
        self._fly(min(now - self._last_step, MAX_FLY_STEP_S))
        self._last_step = now
        fw, fh = glfw.get_framebuffer_size(self.window)
        if fw > 0 and fh > 0:
            self._render(self.view_scene())
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, fw, fh)
        self.ctx.clear(*CLEAR_COLOR, 1.0)
        self.display.draw((self.panel_width_px, 0), self.image_size)
        self.impl.process_inputs()
        imgui.new_frame()
        if self.show_panel:
            self._panel.draw_panel(self, glfw.get_window_size(self.window)[1])
        sx = self._scale()[0]
        self._panel.draw_image_labels(self, self.panel_width_px / sx, self.image_size[0] / sx)
        if imgui.is_any_item_active():  # a slider held: the panel is being dragged
            self.touch()
            self._panel_held = True
        elif self._panel_held:
            self._panel_held = False
            self.release()
        imgui.render()
        self.ctx.error  # noqa: B018  (PyOpenGL raises on any error left pending)
        self.impl.render(imgui.get_draw_data())
        pixels = read_window(self.ctx, (fw, fh)) if capture and fw and fh else None
        glfw.swap_buffers(self.window)
        self.frame_ms = 1e3 * (time.perf_counter() - start)
        return pixels

    def run(self, frames: int | None = None) -> np.ndarray | None:
        """The interactive loop until the window closes; with ``frames`` that many frames, the
        last one read back and returned."""
        pixels = None
        count = 0
        while not glfw.window_should_close(self.window):
            last = frames is not None and count == frames - 1
            pixels = self.step(capture=last, wait=frames is None)
            count += 1
            if frames is not None and count >= frames:
                break
        return pixels

    def close(self) -> None:
        glfw.make_context_current(self.window)
        try:
            self.ctx.error  # noqa: B018  (PyOpenGL raises on any error left pending)
            self.impl.shutdown()
            self._imgui.destroy_context()
            self.display.release()
            self.renderer.release()
        finally:
            glfw.destroy_window(self.window)
            glfw.terminate()

    # --- camera and focus --------------------------------------------------------------------
    def reset_camera(self) -> None:
        self.controls.reset()

    def set_vsync(self, on: bool) -> None:
        self.vsync = bool(on)
        glfw.make_context_current(self.window)
        glfw.swap_interval(1 if self.vsync else 0)

    def depth_at(self, x: int, y: int) -> float | None:
        """View depth of the nearest surface at image pixel (x, y) (y down), from the pinhole
        view's first layer (:mod:`dofsplat.viewer.depth`); an empty pixel takes the nearest
        covered one within 2 pixels; None where there is none."""
        scene = self.view_scene()
        w, h = scene.camera.width, scene.camera.height
        if not (0 <= x < w and 0 <= y < h):
            return None
        return depth_near(self.depths.get(self.renderer, scene), x, y)

    def window_to_image(self, x: float, y: float) -> tuple[int, int] | None:
        """Window coordinates (glfw's, y down) to image pixel coordinates, None off the image."""
        sx, sy = self._scale()
        ix, iy = int(x * sx) - self.panel_width_px, int(y * sy)
        w, h = self.image_size
        return (ix, iy) if 0 <= ix < w and 0 <= iy < h else None

    def focus_at(self, x: float, y: float) -> float | None:
        """Click-to-focus: set the focus distance to the view depth under window point (x, y)."""
        pixel = self.window_to_image(x, y)
        depth = None if pixel is None else self.depth_at(*pixel)
        if depth is None or not depth > 0.0:
            self.message = "no surface under the cursor to focus on"
            return None
        self.apply(focus_distance=depth)
        self.message = f"focused at {depth:.4g}"
        return depth
