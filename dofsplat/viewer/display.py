"""Showing the renderer's image in the window, and reading the window back.

The image (linear RGBA, rows top down) goes to a float texture and is drawn into its part of
the window, sRGB-encoded like ``dofsplat render``'s PNG output (IEC 61966-2-1, clipped to 0..1):
1:1, or scaled up (nearest texel) where it is a reduced-resolution interaction frame.
"""

from pathlib import Path

import moderngl
import numpy as np

from dofsplat.colour import srgb_to_linear
from dofsplat.image_io import write_image
from dofsplat.viewer.overlays import with_alpha

_VERTEX = """
#version 430 core
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    gl_Position = vec4(p, 0.0, 1.0);
}
"""

_FRAGMENT = """
#version 430 core
uniform sampler2D image;       // rows top down, as the renderer returns them
uniform ivec2 origin;          // lower-left corner of the image in the window, pixels
uniform ivec2 shown_size;      // the size it is drawn at, pixels (at least the texture's)
out vec4 out_color;
vec3 srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, greaterThan(c, vec3(0.0031308)));
}
void main() {
    ivec2 size = textureSize(image, 0);
    // Window pixel -> image texel counted from the image's top-left corner (its rows are top
    // down), so the mapping is texel = floor(pixel * size / shown_size) whatever the scale:
    // counting rows from the bottom edge instead would round the other way wherever the
    // scale does not divide the size.
    ivec2 q = ivec2(gl_FragCoord.xy) - origin;
    ivec2 from_top = ivec2(q.x, shown_size.y - 1 - q.y);
    vec3 c = texelFetch(image, from_top * size / shown_size, 0).rgb;
    out_color = vec4(srgb(c), 1.0);
}
"""


class ImageDisplay:
    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self.vao = ctx.vertex_array(self.program, [])
        self.texture: moderngl.Texture | None = None

    def upload(self, image: np.ndarray) -> None:
        h, w = image.shape[:2]
        if self.texture is None or self.texture.size != (w, h):
            if self.texture is not None:
                self.texture.release()
            self.texture = self.ctx.texture((w, h), 4, dtype="f4")
            self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.texture.write(np.ascontiguousarray(image, np.float32).tobytes())

    def draw(self, origin: tuple[int, int], size: tuple[int, int] | None = None) -> None:
        """Draw the image with its lower-left corner at ``origin`` of the bound framebuffer,
        scaled to ``size`` (default: 1:1)."""
        if self.texture is None:
            return
        w, h = size or self.texture.size
        self.ctx.viewport = (origin[0], origin[1], w, h)
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        self.texture.use(location=0)
        self.program["image"].value = 0
        self.program["origin"].value = origin
        self.program["shown_size"].value = (w, h)
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for obj in (self.texture, self.vao, self.program):
            if obj is not None:
                obj.release()
        self.texture = None


def read_window(ctx: moderngl.Context, size: tuple[int, int]) -> np.ndarray:
    """The window's back buffer as (H, W, 3) uint8 sRGB, rows top down (call before swapping)."""
    w, h = size
    data = ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1)
    return np.flipud(np.frombuffer(data, np.uint8).reshape(h, w, 3)).copy()


def write_window_image(path: str | Path, pixels: np.ndarray) -> Path:
    """Write a window read-back (sRGB 8-bit): PNG keeps the 8-bit values exactly, EXR gets them
    decoded to linear (alpha 1)."""
    return write_image(path, with_alpha(srgb_to_linear(pixels / 255.0)))
