"""The alpha-compositing pass of Gaussian-splat captures (``[render] compositing = "alpha"``).
Its NumPy twin is ``dofsplat.reference.alpha.alpha_composite_pass``."""

from dataclasses import dataclass

import moderngl

from dofsplat.constants import DISC_PROFILE_UNIT
from dofsplat.gl.passes import SetupPass
from dofsplat.gl.shaders import load_program, set_uniforms


@dataclass
class AlphaTarget:
    """The alpha pass's RGBA32F targets: (sum T alpha c, A) and (sum T alpha z, 0, 0, A), A the
    composited opacity 1 - T; the second is the postfilter's depth (its .a / .r the inverse of
    the opacity-weighted mean depth, as a layer's sum rho / sum rho z)."""

    image: moderngl.Texture
    depth: moderngl.Texture
    fbo: moderngl.Framebuffer

    # What the postfilter reads of a layer (LayerTarget): the weight in .a of the first, the
    # weighted depth in .r of the second; the depth target holds both.
    @property
    def color_weight(self) -> moderngl.Texture:
        return self.depth

    @property
    def depth_opacity_range(self) -> moderngl.Texture:
        return self.depth

    def release(self) -> None:
        for obj in (self.fbo, self.image, self.depth):
            obj.release()


class AlphaPass:
    """Alpha compositing (NumPy twin: dofsplat.reference.alpha.alpha_composite_pass): the draw
    list, sorted nearest first, drawn in one pass with premultiplied (alpha c, alpha) blended
    front to back ("under": dst += (1 - dst.a) src) into targets cleared to 0 (GL blends in
    primitive order), then the background under it all (rgb += (1 - A) background, A kept)."""

    def __init__(self, ctx: moderngl.Context, disc_profile: moderngl.Texture) -> None:
        self.ctx = ctx
        self.disc_profile = disc_profile
        self.program = load_program(ctx, vertex="splat_quad.vert",
                                    fragment="alpha_composite.frag")
        self.background = load_program(ctx, vertex="fullscreen.vert",
                                       fragment="alpha_background.frag")
        self.background_vao = ctx.vertex_array(self.background, [])
        self._targets: dict[tuple[int, int], AlphaTarget] = {}

    def target(self, size: tuple[int, int]) -> AlphaTarget:
        if size not in self._targets:
            image = self.ctx.texture(size, 4, dtype="f4")
            depth = self.ctx.texture(size, 4, dtype="f4")
            for tex in (image, depth):
                tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._targets[size] = AlphaTarget(image, depth, self.ctx.framebuffer([image, depth]))
        return self._targets[size]

    def run(self, setup: SetupPass, frame_values: dict, size: tuple[int, int],
            background) -> AlphaTarget:
        """Composite the splats ``setup`` set up last, in their order (the sorted draw list)."""
        ctx = self.ctx
        target = self.target(size)
        target.fbo.use()
        target.fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
        self.disc_profile.use(location=DISC_PROFILE_UNIT)
        setup.draw_quads(self.program, {**frame_values, "disc_profile_table": DISC_PROFILE_UNIT})
        # The background under the splats: colour weighted by 1 - A, the opacity A kept.
        ctx.blend_func = (moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE, moderngl.ZERO, moderngl.ONE)
        set_uniforms(self.background, {"background": tuple(float(c) for c in background)})
        self.background_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.disable(moderngl.BLEND)
        return target

    def release(self) -> None:
        for target in self._targets.values():
            target.release()
        self._targets = {}
