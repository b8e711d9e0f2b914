"""Headless OpenGL 4.3 core contexts (EGL first: no display needed)."""

import functools

import moderngl

from dofsplat.errors import DofsplatError

GL_REQUIRED = 430


def create_headless_context() -> moderngl.Context:
    """A standalone context through EGL, falling back to the platform default (GLX/WGL/CGL)."""
    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            return moderngl.create_standalone_context(require=GL_REQUIRED, **kwargs)
        except Exception as err:  # moderngl/glcontext raise plain Exceptions per backend
            errors.append(f"{kwargs.get('backend', 'default')}: {err}")
    raise DofsplatError(
        "cannot create an OpenGL 4.3 core context (" + "; ".join(errors) + "); "
        "install Mesa's EGL (libegl1, libgl1-mesa-dri) for headless rendering"
    )


def gl_renderer(ctx: moderngl.Context) -> str:
    return f"{ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']})"


def on_own_context(method):
    """Make ``self.ctx`` current before a method runs: a process may hold several contexts (a
    second Renderer, the viewer's window, a test's own), and GL calls go to whichever one is
    current. It stays current afterwards (like a freshly created context), so that code using
    ``ctx`` directly after the call keeps working."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        self.ctx.__enter__()
        return method(self, *args, **kwargs)

    return wrapper
