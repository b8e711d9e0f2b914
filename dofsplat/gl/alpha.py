"""The alpha-compositing pass of Gaussian-splat captures (``[render] compositing = "alpha"``).
Its NumPy twin is ``dofsplat.reference.alpha.alpha_composite_pass``."""

from dataclasses import dataclass

import moderngl

from dofsplat.constants import (
    ALPHA_PREVIOUS_COVERAGE_UNIT,
    ALPHA_SLAB_COVERAGE_UNIT,
    DISC_PROFILE_UNIT,
)
from dofsplat.gl.geometry import SplatGeometry
from dofsplat.gl.passes import QUAD_STAGES, SetupPass, SetupSpan, view_uniforms
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.pipeline import AlphaSlabs, pinhole_of
from dofsplat.screen_splats import DEFAULT_MATERIAL
from dofsplat.view import View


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


@dataclass
class SlabTargets:
    """A depth slab's scratch targets (RGBA32F): its pinhole coverage sums (alpha, log(1 -
    alpha)) and its blurred sums (w c, w) and (w z, w t, 0, 0). Two coverage and two colour
    sums, used by turns: a slab's blurred pass reads the previous slab's coverage and its
    resolve the previous slab's colour sums (its seam, alpha_slab_resolve.frag)."""

    coverages: tuple[moderngl.Texture, moderngl.Texture]
    coverage_fbos: tuple[moderngl.Framebuffer, moderngl.Framebuffer]
    colors: tuple[moderngl.Texture, moderngl.Texture]
    depth: moderngl.Texture
    sums_fbos: tuple[moderngl.Framebuffer, moderngl.Framebuffer]

    def release(self) -> None:
        for obj in (*self.coverage_fbos, *self.sums_fbos, *self.coverages, *self.colors,
                    self.depth):
            obj.release()


class AlphaPass:
    """Alpha compositing (NumPy twin: dofsplat.reference.alpha.alpha_composite_pass): the draw
    list, sorted nearest first, composited front to back ("under": dst += (1 - dst.a) src, of
    premultiplied (alpha c, alpha)) into targets cleared to 0, then the background under it all
    (rgb += (1 - A) background, A kept). Without slabs (a pinhole view) one draw composites every
    splat in order (GL blends in primitive order). A blurred view goes segment by segment
    (dofsplat.pipeline.alpha_slabs): a run of sharp splats is drawn the same way; a depth slab
    is drawn twice into scratch targets, unblurred (alpha_slab_coverage.frag: its own pinhole
    coverage) and blurred (alpha_slab_sums.frag: alpha weighted by that coverage per unit
    alpha), and its normalised sums composited as one (alpha_slab_resolve.frag; right behind
    another slab, the share of it beside that one in the pinhole view added to it, not
    composited "over" it: its seam)."""

    def __init__(self, ctx: moderngl.Context, disc_profile: moderngl.Texture) -> None:
        self.ctx = ctx
        self.disc_profile = disc_profile
        self.program, self.coverage_program, self.sums_program = (
            load_program(ctx, fragment=f"{name}.frag", **QUAD_STAGES)
            for name in ("alpha_composite", "alpha_slab_coverage", "alpha_slab_sums"))
        self.resolve = load_program(ctx, vertex="fullscreen.vert",
                                    fragment="alpha_slab_resolve.frag")
        self.resolve_vao = ctx.vertex_array(self.resolve, [])
        self.background = load_program(ctx, vertex="fullscreen.vert",
                                       fragment="alpha_background.frag")
        self.background_vao = ctx.vertex_array(self.background, [])
        self._targets: dict[tuple[int, int], AlphaTarget] = {}
        self._slab_targets: dict[tuple[int, int], SlabTargets] = {}

    def _texture(self, size: tuple[int, int]) -> moderngl.Texture:
        tex = self.ctx.texture(size, 4, dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def target(self, size: tuple[int, int]) -> AlphaTarget:
        if size not in self._targets:
            image, depth = self._texture(size), self._texture(size)
            self._targets[size] = AlphaTarget(image, depth, self.ctx.framebuffer([image, depth]))
        return self._targets[size]

    def _slab_target(self, size: tuple[int, int]) -> SlabTargets:
        if size not in self._slab_targets:
            depth, *pairs = (self._texture(size) for _ in range(5))
            coverages, colors = (pairs[0], pairs[1]), (pairs[2], pairs[3])
            self._slab_targets[size] = SlabTargets(
                coverages, tuple(self.ctx.framebuffer([c]) for c in coverages), colors, depth,
                tuple(self.ctx.framebuffer([c, depth]) for c in colors))
        return self._slab_targets[size]

    def run(self, setup: SetupPass, geometry: SplatGeometry, view: View, count: int,
            background, slabs: AlphaSlabs | None = None) -> AlphaTarget:
        """Composite the first ``count`` entries of the uploaded draw list (in that order),
        by the segments of ``slabs`` where given; ``setup`` sets up each segment (transform
        feedback keeps its order) before it is drawn."""
        size = (view.width, view.height)
        ctx = self.ctx
        target = self.target(size)
        target.fbo.use()
        target.fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.FUNC_ADD
        self.disc_profile.use(location=DISC_PROFILE_UNIT)
        frame_values = {**view_uniforms(view), "disc_profile_table": DISC_PROFILE_UNIT,
                        "slab_coverage": ALPHA_SLAB_COVERAGE_UNIT,
                        "previous_coverage": ALPHA_PREVIOUS_COVERAGE_UNIT}
        # A slab's pinhole pass: the same splats set up without CoC blur (peak opacity, sharp
        # kernel).
        pinhole = pinhole_of(view)
        segments = [(0, count, False)] if slabs is None else slabs.segments(count)
        turn, after_slab = 0, False  # the colour sums this slab takes; the segment before it
        for first, n, summed in segments:
            if n == 0:
                continue
            span = [SetupSpan(first, n, DEFAULT_MATERIAL)]  # captures: no facing, no shading
            if not summed:
                after_slab = False
                setup.run(geometry, view, span)
                target.fbo.use()
                ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
                setup.draw_quads(self.program, frame_values)
                continue
            scratch = self._slab_target(size)
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            setup.run(geometry, pinhole, span)
            scratch.coverage_fbos[turn].use()
            scratch.coverage_fbos[turn].clear(0.0, 0.0, 0.0, 0.0)
            setup.draw_quads(self.coverage_program, frame_values)
            setup.run(geometry, view, span)
            scratch.sums_fbos[turn].use()
            scratch.sums_fbos[turn].clear(0.0, 0.0, 0.0, 0.0)
            scratch.coverages[turn].use(location=ALPHA_SLAB_COVERAGE_UNIT)
            scratch.coverages[1 - turn].use(location=ALPHA_PREVIOUS_COVERAGE_UNIT)
            setup.draw_quads(self.sums_program, {**frame_values, "after_slab": after_slab})
            target.fbo.use()
            ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
            scratch.colors[turn].use(location=0)
            scratch.depth.use(location=1)
            scratch.colors[1 - turn].use(location=2)
            set_uniforms(self.resolve, {"slab_color": 0, "slab_depth": 1, "previous_color": 2,
                                        "after_slab": after_slab})
            self.resolve_vao.render(moderngl.TRIANGLES, vertices=3)
            turn, after_slab = 1 - turn, True
        target.fbo.use()
        # The background under the splats: colour weighted by 1 - A, the opacity A kept.
        ctx.blend_func = (moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE, moderngl.ZERO, moderngl.ONE)
        set_uniforms(self.background, {"background": tuple(float(c) for c in background)})
        self.background_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.disable(moderngl.BLEND)
        return target

    def release(self) -> None:
        for target in [*self._targets.values(), *self._slab_targets.values()]:
            target.release()
        self._targets, self._slab_targets = {}, {}
