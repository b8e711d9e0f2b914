"""The viewer window: a glfw window (GL 4.3 core, :mod:`dofsplat.viewer.window`) whose context
the ``Renderer`` renders on, the image drawn 1:1 beside a Dear ImGui panel
(:mod:`dofsplat.viewer.panel`, which sees the viewer as a
:class:`~dofsplat.viewer.state.PanelHost`), and the input handlers
(:mod:`dofsplat.viewer.input`). ``step`` runs one frame (events, render when something changed,
draw, swap) and can read the window back.

With method ``accum`` the lens-sample views are rendered one per frame while the view is still
and averaged, in an order that spreads the first samples over the lens: after all of them the
image is the one ``render(method="accum")`` gives (the same views, averaged). One view at a time
is drawn with the Renderer's per-view API (``Renderer.render_view``, and ``render_stats`` for
the panel's figures).
"""

import dataclasses
import time
import tomllib
from pathlib import Path

import glfw
import moderngl
import numpy as np

from dofsplat.constants import EMPTY_COVERAGE, MAX_LAYERS
from dofsplat.errors import DofsplatError
from dofsplat.gl.renderer import Renderer
from dofsplat.image_io import check_output_path, write_image
from dofsplat.scene import Scene
from dofsplat.scene.overrides import apply_overrides
from dofsplat.viewer.controls import OrbitCamera
from dofsplat.viewer.display import ImageDisplay, read_window
from dofsplat.viewer.input import FLY_KEYS, MAX_FLY_STEP_S, InputHandlers
from dofsplat.viewer.state import Limits
from dofsplat.viewer.window import GL_VERSION, check_display, import_ui, open_window

#: Window colour around the image (behind the panel), sRGB.
CLEAR_COLOR = (0.1, 0.1, 0.11)


def _spread_order(points: np.ndarray) -> list[int]:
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


class Viewer(InputHandlers):
    """One viewer window on ``scene``. ``source`` is the scene's TOML (for writing it back with
    its models); ``save_prefix`` names the files the keys save."""

    def __init__(self, scene: Scene, *, source: Path | None = None, vsync: bool = True,
                 show_panel: bool = True, save_prefix: str = "dofsplat-view") -> None:
        check_display()
        imgui, glfw_renderer = import_ui()
        from dofsplat.viewer import panel  # imports imgui-bundle

        self._imgui, self._panel = imgui, panel
        self.source = Path(source) if source is not None else scene.path
        self.scene = scene
        self.limits = Limits.of(scene)
        self.scene_focal_length = _scene_focal_length(self.source)
        self.focal_length = panel.focal_length(scene.camera.fov_y, self.scene_focal_length)
        self.controls = OrbitCamera(scene.camera)
        self.show_panel = show_panel
        self.save_prefix = save_prefix
        self.message = ""
        self.stats: dict[str, object] = {}
        self.image: np.ndarray | None = None
        self.frame_ms = 0.0
        self._key: tuple | None = None
        self._accum: dict | None = None
        self._last_step = time.perf_counter()

        self.window = open_window(scene.camera.width + panel.PANEL_WIDTH * show_panel,
                                   scene.camera.height, f"dofsplat view - {_name(self.source)}")
        try:
            try:
                self.ctx = moderngl.create_context(require=GL_VERSION[0] * 100
                                                   + GL_VERSION[1] * 10)
            except Exception as err:  # moderngl raises plain Exceptions
                raise DofsplatError(f"cannot use the window's OpenGL context: {err}") from None
            self.renderer = Renderer(self.ctx)
            self.ctx.error  # noqa: B018  (reading clears errors that ctx.info's queries left)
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

    @property
    def accumulating(self) -> bool:
        return self._accum is not None

    @property
    def accum_count(self) -> int:
        return self._accum["count"] if self._accum else 0

    @property
    def accum_total(self) -> int:
        return len(self._accum["frames"]) if self._accum else 0

    # --- rendering ---------------------------------------------------------------------------
    def _render(self, scene: Scene) -> bool:
        """Render what changed; returns whether the image is new."""
        key = (scene.camera, scene.lens, scene.render)
        progressive = scene.render.method == "accum" and scene.lens.aperture_radius > 0.0
        if key != self._key:
            self._key = key
            self._accum = None
            if progressive:
                frames = self.renderer.views(scene, "accum", scene.render.samples)
                eyes = np.array([f.eye_local for f in frames])  # the eye moves across the lens
                offsets = eyes - eyes.mean(axis=0)
                self._accum = {"frames": frames, "order": _spread_order(offsets), "count": 0,
                               "layers": 0, "sum": None}
            else:
                self.image = self.renderer.render(scene)
                self.stats = dict(self.renderer.stats)
                self.display.upload(self.image)
                return True
        acc = self._accum
        if acc is None or acc["count"] >= len(acc["frames"]):
            return False
        start = time.perf_counter()
        frame = acc["frames"][acc["order"][acc["count"]]]
        # One lens-sample view, as Renderer.render(method="accum") renders each of them.
        image, used = self.renderer.render_view(scene, frame)
        view = image.astype(np.float64)
        acc["sum"] = view if acc["sum"] is None else acc["sum"] + view
        acc["count"] += 1
        acc["layers"] = max(acc["layers"], used)
        self.image = (acc["sum"] / acc["count"]).astype(np.float32)
        ms = 1e3 * (time.perf_counter() - start)
        self.stats = self.renderer.render_stats(scene, "accum", acc["frames"], ms, acc["layers"])
        self.display.upload(self.image)
        return True

    def _idle(self) -> bool:
        """Nothing to render: wait for events instead of spinning."""
        if self._held & FLY_KEYS.keys():
            return False
        if self._accum is not None and self._accum["count"] < len(self._accum["frames"]):
            return False
        scene = self.view_scene()
        return (scene.camera, scene.lens, scene.render) == self._key

    # --- one frame ---------------------------------------------------------------------------
    def step(self, *, capture: bool = False, wait: bool = False) -> np.ndarray | None:
        """One frame: events, WASD motion, render if needed, image and panel, swap. With
        ``capture`` the window (panel included) is returned as (H, W, 3) uint8 sRGB."""
        imgui = self._imgui
        glfw.make_context_current(self.window)
        start = time.perf_counter()
        if wait and self._idle():
            glfw.wait_events_timeout(0.5)
        else:
            glfw.poll_events()
        now = time.perf_counter()
        self._fly(min(now - self._last_step, MAX_FLY_STEP_S))
        self._last_step = now
        fw, fh = glfw.get_framebuffer_size(self.window)
        if fw > 0 and fh > 0:
            self._render(self.view_scene())
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, fw, fh)
        self.ctx.clear(*CLEAR_COLOR, 1.0)
        self.display.draw((self.panel_width_px, 0))
        self.impl.process_inputs()
        imgui.new_frame()
        if self.show_panel:
            self._panel.draw_panel(self, glfw.get_window_size(self.window)[1])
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

    # --- actions -----------------------------------------------------------------------------
    def reset_camera(self) -> None:
        self.controls.reset()

    def set_vsync(self, on: bool) -> None:
        self.vsync = bool(on)
        glfw.make_context_current(self.window)
        glfw.swap_interval(1 if self.vsync else 0)

    def depth_at(self, x: int, y: int) -> float | None:
        """View depth of the nearest surface at image pixel (x, y) (y down), from the pinhole
        view's first layer (level 0): Σρz / Σρ. Empty pixels take the nearest covered one
        within 2 pixels; None where there is none."""
        scene = self.view_scene()
        w, h = scene.camera.width, scene.camera.height
        if not (0 <= x < w and 0 <= y < h):
            return None
        pinhole = apply_overrides(scene, aperture_radius=0.0)
        pinhole = dataclasses.replace(pinhole, render=dataclasses.replace(pinhole.render,
                                                                          layers=1))
        frame = self.renderer.views(pinhole, "postfilter")[0]  # the pinhole centre view
        layers = self.renderer.view_layers(pinhole, frame)
        self._key = None  # the view's index buffer now holds level 0: render afresh next
        if not layers.color_weights:
            return None
        weight = layers.color_weights[0][..., 3]
        depth_sum = layers.depth_opacity_ranges[0][..., 0]
        row = h - 1 - y  # GL orientation: row 0 at the bottom
        best = None
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                r, c = row + dy, x + dx
                if 0 <= r < h and 0 <= c < w and weight[r, c] > EMPTY_COVERAGE:
                    d2 = dx * dx + dy * dy
                    if best is None or d2 < best[0]:
                        best = (d2, float(depth_sum[r, c] / weight[r, c]))
        return None if best is None else best[1]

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

    def _next_path(self, suffix: str) -> Path:
        n = 1
        while Path(f"{self.save_prefix}-{n:03d}{suffix}").exists():
            n += 1
        return Path(f"{self.save_prefix}-{n:03d}{suffix}")

    def save_image(self, path: str | Path | None = None, *, exr: bool = False) -> Path | None:
        """Write the rendered image (no panel): PNG sRGB 8-bit, or EXR linear RGBA."""
        if self.image is None:
            return None
        path = Path(path) if path is not None else self._next_path(".exr" if exr else ".png")
        try:
            write_image(check_output_path(path), self.image)
        except DofsplatError as err:
            self.message = str(err)
            return None
        self.message = f"wrote {path}"
        return path

    def save_scene(self, path: str | Path | None = None) -> Path | None:
        """Write the current camera, lens and render settings (with the source's lights and
        models) as a scene TOML that ``load_scene`` reads back to the same view."""
        from dofsplat.viewer.toml_writer import write_scene_toml

        if self.source is None:
            self.message = "the scene has no TOML file to copy its models from"
            return None
        path = Path(path) if path is not None else self._next_path(".toml")
        try:
            write_scene_toml(path, self.view_scene(), self.source)
        except DofsplatError as err:
            self.message = str(err)
            return None
        self.message = f"wrote {path}"
        return path

def _name(source: Path | None) -> str:
    return source.name if source is not None else "scene"


def _scene_focal_length(source: Path | None) -> float | None:
    """``lens.focal_length`` of the scene TOML, where it gives one."""
    if source is None:
        return None
    try:
        value = tomllib.loads(Path(source).read_text(encoding="utf-8")).get("lens", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    value = value.get("focal_length") if isinstance(value, dict) else None
    return float(value) if isinstance(value, int | float) and value > 0 else None
