"""The viewer's platform: whether a window can open, the optional UI packages, and the glfw
window with its OpenGL 4.3 core context. Each failure is one line that says what to install or
how to run headless."""

import os
import sys

import glfw

from dofsplat.errors import DofsplatError

GL_VERSION = (4, 3)

NO_DISPLAY = (
    "no display to open the viewer window on ({why}); run it under a virtual X server, e.g. "
    "`xvfb-run -a dofsplat view` (Debian/Ubuntu: apt-get install xvfb), or render without a "
    "window: `dofsplat render` works headless"
)


def check_display() -> None:
    """Fail early, in one line, where no window can be opened (Linux needs an X display;
    Wayland sessions provide one through XWayland)."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise DofsplatError(NO_DISPLAY.format(why="DISPLAY is not set"))


def import_ui():
    """Dear ImGui and its glfw backend (the 'viewer' extra), or a one-line error naming it."""
    try:
        import OpenGL.GL  # noqa: F401  (imgui-bundle's Python GL backend draws with PyOpenGL)
        from imgui_bundle import imgui
        from imgui_bundle.python_backends.glfw_backend import GlfwRenderer
    except ImportError as err:
        raise DofsplatError(
            f"the viewer needs the 'viewer' extra ({err}): pip install 'dofsplat[viewer]' "
            "(imgui-bundle, PyOpenGL)") from None
    return imgui, GlfwRenderer


def open_window(width: int, height: int, title: str):
    """A glfw window with a current OpenGL 4.3 core context."""
    previous = glfw.ERROR_REPORTING
    glfw.ERROR_REPORTING = "exception"
    try:
        if sys.platform.startswith("linux") and hasattr(glfw, "PLATFORM_X11"):
            glfw.init_hint(glfw.PLATFORM, glfw.PLATFORM_X11)  # PyOpenGL and moderngl use GLX
        glfw.init()
    except glfw.GLFWError as err:
        glfw.ERROR_REPORTING = previous
        raise DofsplatError(NO_DISPLAY.format(why=f"glfw: {err}")) from None
    try:
        glfw.default_window_hints()
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, GL_VERSION[0])
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, GL_VERSION[1])
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        window = glfw.create_window(width, height, title, None, None)
        glfw.make_context_current(window)
    except glfw.GLFWError as err:
        glfw.terminate()
        raise DofsplatError(f"cannot open an OpenGL {GL_VERSION[0]}.{GL_VERSION[1]} core "
                            f"window: {err}") from None
    finally:
        glfw.ERROR_REPORTING = previous
    return window
