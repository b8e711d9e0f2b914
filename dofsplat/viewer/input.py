"""The viewer's input: the glfw callbacks (``on_key``, ``on_cursor_pos``, ``on_mouse_button``,
``on_scroll``) and the WASD fly motion, as a part of :class:`dofsplat.viewer.app.Viewer`.

The callbacks are public so that tests drive the viewer exactly as a user's input would. Input
over the image moves the camera (drag: orbit; right, middle or shift drag: pan; wheel: zoom;
click: focus there); input over the panel goes to Dear ImGui. A move calls ``touch``: the viewer
renders interaction frames until input stops (``release``: the button or key let go, or no
input for a moment). The handlers only change the camera's state, so however many events a
frame's ``poll_events`` delivers, the frame renders once, with the last.
"""

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import glfw

from dofsplat.viewer.controls import OrbitCamera

#: A press and release closer than this (window pixels) is a click (focus), not a drag (orbit).
CLICK_SLOP_PX = 3.0
#: Longest time step of the WASD fly motion: a slow frame must not throw the camera far away.
MAX_FLY_STEP_S = 0.25
FLY_KEYS = {  # key: (forward, right, up)
    glfw.KEY_W: (1, 0, 0), glfw.KEY_S: (-1, 0, 0), glfw.KEY_D: (0, 1, 0),
    glfw.KEY_A: (0, -1, 0), glfw.KEY_E: (0, 0, 1), glfw.KEY_Q: (0, 0, -1),
}


class InputHandlers:
    """The Viewer's input callbacks. They act through the Viewer's camera controls, actions and
    coordinate mapping (declared below); the Viewer calls ``attach_input`` once its window and
    imgui backend exist."""

    controls: OrbitCamera
    window: Any  # the glfw window
    io: Any  # imgui's IO: where input over the panel goes
    impl: Any  # imgui's glfw backend
    show_panel: bool
    vsync: bool
    _imgui: Any
    _held: set[int]  # keys held down (fly keys and shift)
    _drag: dict | None  # the mouse button held over the image: its start and kind
    _imgui_buttons: set[int]  # mouse buttons pressed over the panel
    _cursor: tuple[float, float]

    if TYPE_CHECKING:  # provided by the Viewer
        def save_image(self, path=None, *, exr: bool = False) -> Path | None: ...
        def save_scene(self, path=None) -> Path | None: ...
        def reset_camera(self) -> None: ...
        def set_vsync(self, on: bool) -> None: ...
        def window_to_image(self, x: float, y: float) -> tuple[int, int] | None: ...
        def focus_at(self, x: float, y: float) -> float | None: ...
        def touch(self) -> None: ...
        def release(self) -> None: ...
        def next_overlay(self) -> None: ...
        def set_compare(self, on: bool) -> None: ...
        def save_comparison(self, prefix=None): ...
        def add_keyframe(self) -> int: ...
        def write_keyframes(self, path=None) -> Path | None: ...
        def on_drop(self, window, paths: list[str]) -> None: ...
        frames: Any
        heat_map: bool
        def _scale(self) -> tuple[float, float]: ...
        @property
        def image_size(self) -> tuple[int, int]: ...

    def attach_input(self) -> None:
        """Start with no key or button held and route the window's input to the callbacks."""
        self._held = set()
        self._drag = None
        self._imgui_buttons = set()
        self._cursor = tuple(glfw.get_cursor_pos(self.window))
        glfw.set_key_callback(self.window, self.on_key)
        glfw.set_char_callback(self.window, self.impl.char_callback)
        glfw.set_cursor_pos_callback(self.window, self.on_cursor_pos)
        glfw.set_mouse_button_callback(self.window, self.on_mouse_button)
        glfw.set_scroll_callback(self.window, self.on_scroll)
        glfw.set_drop_callback(self.window, self.on_drop)

    def _imgui_wants_mouse(self) -> bool:
        imgui = self._imgui
        return imgui.is_any_item_active() or imgui.is_popup_open(
            "", imgui.PopupFlags_.any_popup)

    def on_key(self, window, key: int, scancode: int, action: int, mods: int) -> None:
        self.impl.keyboard_callback(window, key, scancode, action, mods)
        if action == glfw.RELEASE:
            if key in self._held and key in FLY_KEYS and not (self._held - {key}) & FLY_KEYS.keys():
                self.release()  # the last fly key let go
            self._held.discard(key)
            return
        if self.io.want_capture_keyboard:
            return
        if key in FLY_KEYS:
            self._held.add(key)
        if action != glfw.PRESS:
            return
        shift = bool(mods & glfw.MOD_SHIFT)
        if key == glfw.KEY_P:
            self.save_image(exr=shift)
        elif key == glfw.KEY_T:
            self.save_scene()
        elif key == glfw.KEY_R:
            self.reset_camera()
        elif key == glfw.KEY_V:
            self.set_vsync(not self.vsync)
        elif key == glfw.KEY_O:
            self.next_overlay()
        elif key == glfw.KEY_C:
            self.set_compare(not self.frames.compare)
        elif key == glfw.KEY_H:
            self.heat_map = not self.heat_map
        elif key == glfw.KEY_X:
            self.save_comparison()
        elif key == glfw.KEY_K:
            self.add_keyframe()
        elif key == glfw.KEY_B:
            self.write_keyframes()
        elif key in (glfw.KEY_F1, glfw.KEY_TAB):
            self.show_panel = not self.show_panel
        elif key == glfw.KEY_ESCAPE:
            glfw.set_window_should_close(self.window, True)
        if key in (glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT):
            self._held.add(key)

    def _fly(self, seconds: float) -> None:
        moves = [FLY_KEYS[k] for k in self._held if k in FLY_KEYS]
        if moves:
            forward, right, up = (sum(m[i] for m in moves) for i in range(3))
            fast = bool(self._held & {glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT})
            self.controls.fly(forward, right, up, seconds, fast)
            self.touch()

    def on_cursor_pos(self, window, x: float, y: float) -> None:
        self.io.add_mouse_pos_event(x, y)
        px, py = self._cursor
        self._cursor = (x, y)
        drag = self._drag
        if drag is None:
            return
        if not drag["moved"]:
            if math.hypot(x - drag["start"][0], y - drag["start"][1]) < CLICK_SLOP_PX:
                return
            drag["moved"] = True
            px, py = drag["start"]
        sx, sy = self._scale()
        dx, dy = (x - px) * sx, (y - py) * sy
        if drag["pan"]:
            self.controls.pan(dx, dy, self.image_size[1])
        else:
            self.controls.orbit(dx, dy)
        self.touch()

    def on_mouse_button(self, window, button: int, action: int, mods: int) -> None:
        x, y = self._cursor
        if action == glfw.PRESS:
            on_image = self.window_to_image(x, y) is not None
            if on_image and self._drag is None and not self._imgui_wants_mouse():
                pan = button != glfw.MOUSE_BUTTON_LEFT or bool(mods & glfw.MOD_SHIFT)
                self._drag = {"button": button, "start": (x, y), "moved": False, "pan": pan}
                return
            self._imgui_buttons.add(button)
            self.io.add_mouse_button_event(button, True)
            return
        if button in self._imgui_buttons:
            self._imgui_buttons.discard(button)
            self.io.add_mouse_button_event(button, False)
        drag = self._drag
        if drag is not None and drag["button"] == button:
            self._drag = None
            if drag["moved"]:
                self.release()
            if not drag["moved"] and not drag["pan"]:
                self.focus_at(x, y)

    def on_scroll(self, window, dx: float, dy: float) -> None:
        if self.window_to_image(*self._cursor) is not None and not self._imgui_wants_mouse():
            self.controls.zoom(dy)
            self.touch()
        else:
            self.io.add_mouse_wheel_event(dx, dy)
