"""The alpha-compositing pass of Gaussian-splat captures (``[render] compositing = "alpha"``).
Its NumPy twin is ``dofsplat.reference.alpha.alpha_composite_pass``."""

from dataclasses import dataclass

import moderngl
import numpy as np

from dofsplat.constants import (
    ALPHA_SLAB_LEVEL_RADIUS_PX,
    ALPHA_SLAB_REACH_TILE,
    DISC_PROFILE_UNIT,
)
from dofsplat.disc_gather import lattice_area_table, level_sizes, slab_top_level
from dofsplat.gl.geometry import SplatGeometry
from dofsplat.gl.passes import QUAD_STAGES, SetupPass, SetupSpan, view_uniforms
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.pipeline import AlphaSlabs, guard_banded, pinhole_of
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


#: A scissor box: (x, y, width, height) in a target's pixels, from its lower left corner.
Box = tuple[int, int, int, int]


def _gather_box(slabs: AlphaSlabs, index: int, view: View) -> Box:
    """The view's pixels that slab ``index``'s discs can reach: the box of its unblurred
    footprints (AlphaSlabs.bounds_px) grown by its largest CoC radius and a pixel, clipped to
    the view (empty when it lies outside)."""
    x0, y0, x1, y1 = slabs.bounds_px[index]
    grow = float(slabs.coc_px_max[index]) + 1.0
    left, bottom = (int(np.clip(np.floor(v - grow), 0, n))
                    for v, n in ((x0, view.width), (y0, view.height)))
    right, top = (int(np.clip(np.ceil(v + grow), 0, n))
                  for v, n in ((x1, view.width), (y1, view.height)))
    return left, bottom, max(right - left, 0), max(top - bottom, 0)


def _level_box(box: Box, level: int, guard_px: int, size: tuple[int, int]) -> Box:
    """The texels of pyramid level ``level`` (of ``size``) that the view pixels of ``box``
    interpolate between: the box in the banded image over 2^level, a texel more a side."""
    scale = 2 ** level
    x, y, w, h = box
    left, bottom = max((x + guard_px) // scale - 1, 0), max((y + guard_px) // scale - 1, 0)
    right = min(-(-(x + w + guard_px) // scale) + 1, size[0])
    top = min(-(-(y + h + guard_px) // scale) + 1, size[1])
    return left, bottom, max(right - left, 0), max(top - bottom, 0)


@dataclass
class SlabLevel:
    """One level of a depth slab's pyramid (RGBA32F pairs at the level's size): its sums
    (C, A) and (A z, A t, 0, 0), the fields it spreads (alpha_slab_prepare.frag) and, above
    level 0 (whose gather lands in the view's sums), what its gather received; and the widest
    disc of each tile of its sources (alpha_slab_reach.frag)."""

    sums: tuple[moderngl.Texture, moderngl.Texture]
    sums_fbo: moderngl.Framebuffer
    prepared: tuple[moderngl.Texture, moderngl.Texture]
    prepared_fbo: moderngl.Framebuffer
    gathered: tuple[moderngl.Texture, moderngl.Texture] | None
    gathered_fbo: moderngl.Framebuffer | None
    reach_tiles: moderngl.Texture  # R32F, a texel per ALPHA_SLAB_REACH_TILE^2 texels
    reach_fbo: moderngl.Framebuffer

    def release(self) -> None:
        for obj in (self.sums_fbo, self.prepared_fbo, self.gathered_fbo, self.reach_fbo,
                    *self.sums, *self.prepared, *(self.gathered or ()), self.reach_tiles):
            if obj is not None:
                obj.release()


@dataclass
class SlabTargets:
    """A depth slab's scratch targets (RGBA32F): its pinhole image over the guard band,
    (sum T alpha c, A) and (sum T alpha z, 0, 0, A), its pyramid's levels, and at the view's
    size its gathered sums (w C, w A) and (w A z, w A t, 0, 0). Two of the pinhole images and
    two colour sums, used by turns: a slab's sources read the previous slab's pinhole coverage
    and its resolve the previous slab's colour sums (its seam, alpha_slab_resolve.frag)."""

    pinhole_colors: tuple[moderngl.Texture, moderngl.Texture]
    pinhole_depths: tuple[moderngl.Texture, moderngl.Texture]
    pinhole_fbos: tuple[moderngl.Framebuffer, moderngl.Framebuffer]
    levels: list[SlabLevel]
    colors: tuple[moderngl.Texture, moderngl.Texture]
    depth: moderngl.Texture
    sums_fbos: tuple[moderngl.Framebuffer, moderngl.Framebuffer]

    def release(self) -> None:
        for level in self.levels:
            level.release()
        for obj in (*self.pinhole_fbos, *self.sums_fbos, *self.pinhole_colors,
                    *self.pinhole_depths, *self.colors, self.depth):
            obj.release()


class AlphaPass:
    """Alpha compositing (NumPy twin: dofsplat.reference.alpha.alpha_composite_pass): the draw
    list, sorted nearest first, composited front to back ("under": dst += (1 - dst.a) src, of
    premultiplied (alpha c, alpha)) into targets cleared to 0, then the background under it all
    (rgb += (1 - A) background, A kept). Without slabs (a pinhole view) one draw composites every
    splat in order (GL blends in primitive order). A blurred view goes segment by segment
    (dofsplat.pipeline.alpha_slabs): a run of sharp splats is drawn the same way; a depth slab
    is drawn unblurred, the same way, into a guard-banded scratch image (its own pinhole
    image), which the slab passes spread by each pixel's CoC disc on a pyramid (_blur_slab:
    alpha_slab_sources, _prepare, _reach, _gather, _upsample, _downsample.frag); the gathered
    sums are composited as one (alpha_slab_resolve.frag; right behind another slab, the share
    of it beside that one in the pinhole view added to it, not composited "over" it: its
    seam)."""

    def __init__(self, ctx: moderngl.Context, disc_profile: moderngl.Texture) -> None:
        self.ctx = ctx
        self.disc_profile = disc_profile
        self.program = load_program(ctx, fragment="alpha_composite.frag", **QUAD_STAGES)
        (self.sources, self.downsample, self.prepare, self.reach, self.gather, self.upsample,
         self.resolve, self.background) = (
            load_program(ctx, vertex="fullscreen.vert", fragment=f"{name}.frag")
            for name in ("alpha_slab_sources", "alpha_slab_downsample", "alpha_slab_prepare",
                         "alpha_slab_reach", "alpha_slab_gather", "alpha_slab_upsample",
                         "alpha_slab_resolve", "alpha_background"))
        self._fullscreen = {program: ctx.vertex_array(program, [])
                            for program in (self.sources, self.downsample, self.prepare,
                                            self.reach, self.gather, self.upsample,
                                            self.resolve, self.background)}
        table = lattice_area_table()
        self.lattice_area = ctx.texture((len(table), 1), 1, table.tobytes(), dtype="f4")
        self.lattice_area.filter = (moderngl.NEAREST, moderngl.NEAREST)
        set_uniforms(self.sources, {"pinhole_color": 0, "pinhole_depth": 1, "previous_color": 2})
        for program in (self.downsample, self.prepare, self.upsample):
            set_uniforms(program, {"level_color": 0, "level_depth": 1})
        set_uniforms(self.prepare, {"lattice_area_table": 3})
        set_uniforms(self.reach, {"prepared_depth": 1})
        set_uniforms(self.gather, {"prepared_color": 0, "prepared_depth": 1, "reach_tiles": 2})
        set_uniforms(self.resolve, {"slab_color": 0, "slab_depth": 1, "previous_color": 2})
        self._targets: dict[tuple[int, int], AlphaTarget] = {}
        self._slab_targets: dict[tuple[int, int, int], SlabTargets] = {}

    def _texture(self, size: tuple[int, int]) -> moderngl.Texture:
        tex = self.ctx.texture(size, 4, dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def target(self, size: tuple[int, int]) -> AlphaTarget:
        if size not in self._targets:
            image, depth = self._texture(size), self._texture(size)
            self._targets[size] = AlphaTarget(image, depth, self.ctx.framebuffer([image, depth]))
        return self._targets[size]

    def _pair(self, size: tuple[int, int]) -> tuple[tuple[moderngl.Texture, moderngl.Texture],
                                                     moderngl.Framebuffer]:
        pair = (self._texture(size), self._texture(size))
        return pair, self.ctx.framebuffer(list(pair))

    def _slab_target(self, size: tuple[int, int], guard_px: int) -> SlabTargets:
        """The slab scratch for this view size and guard band; one is kept (the guard follows
        the aperture, which the viewer's slider changes frame by frame)."""
        key = (*size, guard_px)
        if key not in self._slab_targets:
            for old in self._slab_targets.values():
                old.release()
            self._slab_targets.clear()
            banded = (size[0] + 2 * guard_px, size[1] + 2 * guard_px)
            pinholes = (self._pair(banded), self._pair(banded))
            levels = []
            for level, level_size in enumerate(level_sizes(banded, slab_top_level(guard_px))):
                gathered, gathered_fbo = self._pair(level_size) if level else (None, None)
                tiles = self.ctx.texture(tuple(-(-n // ALPHA_SLAB_REACH_TILE)
                                               for n in level_size), 1, dtype="f4")
                tiles.filter = (moderngl.NEAREST, moderngl.NEAREST)
                levels.append(SlabLevel(*self._pair(level_size), *self._pair(level_size),
                                        gathered, gathered_fbo, tiles,
                                        self.ctx.framebuffer([tiles])))
            colors, depth = (self._texture(size), self._texture(size)), self._texture(size)
            self._slab_targets[key] = SlabTargets(
                tuple(p[0][0] for p in pinholes), tuple(p[0][1] for p in pinholes),
                tuple(p[1] for p in pinholes), levels,
                colors, depth, tuple(self.ctx.framebuffer([c, depth]) for c in colors))
        return self._slab_targets[key]

    def _render(self, program: moderngl.Program, fbo: moderngl.Framebuffer,
                textures: tuple[moderngl.Texture, ...], values: dict[str, object],
                box: Box | None = None) -> None:
        """One full-screen pass of ``program`` into ``fbo`` (only its pixels in ``box``),
        ``textures`` on units 0, 1, ..."""
        fbo.scissor = box
        fbo.use()
        for unit, texture in enumerate(textures):
            texture.use(location=unit)
        set_uniforms(program, values)
        self._fullscreen[program].render(moderngl.TRIANGLES, vertices=3)
        fbo.scissor = None

    def _blur_slab(self, scratch: SlabTargets, turn: int, after_slab: bool, reach_px: float,
                   view: View, guard_px: int, box: Box) -> None:
        """The slab's pinhole image (scratch turn ``turn``) spread by its CoC discs into the
        view's sums ``scratch.sums_fbos[turn]``, on its pyramid (twin:
        dofsplat.reference.alpha.slab_blur): sources, then per level its fields prepared and
        gathered (a coarse level's interpolated and added to the sums) and the next level.
        The gathers and the sums run in ``box`` only (the sums cleared elsewhere), the view
        pixels the slab's discs can reach."""
        ctx = self.ctx
        ctx.disable(moderngl.BLEND)
        scratch.sums_fbos[turn].clear(0.0, 0.0, 0.0, 0.0)
        top = slab_top_level(reach_px)
        lens = {"coc_per_inverse_depth": view.coc_per_inverse_depth,
                "inverse_focus": view.inverse_focus, "top_level": top}
        self._render(self.sources, scratch.levels[0].sums_fbo,
                     (scratch.pinhole_colors[turn], scratch.pinhole_depths[turn],
                      scratch.pinhole_colors[1 - turn]), {"after_slab": after_slab})
        self.lattice_area.use(location=3)
        for level in range(top + 1):
            current = scratch.levels[level]
            self._render(self.prepare, current.prepared_fbo, current.sums,
                         {**lens, "level": level})
            self._render(self.reach, current.reach_fbo, current.prepared, {})
            reach = min(2.0 * ALPHA_SLAB_LEVEL_RADIUS_PX, reach_px / 2.0 ** level)
            sources = (*current.prepared, current.reach_tiles)
            if level == 0:
                self._render(self.gather, scratch.sums_fbos[turn], sources,
                             {"origin": guard_px, "reach": reach}, box)
            else:
                self._render(self.gather, current.gathered_fbo, sources,
                             {"origin": 0, "reach": reach},
                             _level_box(box, level, guard_px, current.gathered[0].size))
                ctx.enable(moderngl.BLEND)
                ctx.blend_func = moderngl.ONE, moderngl.ONE
                self._render(self.upsample, scratch.sums_fbos[turn], current.gathered,
                             {"level": level, "guard_px": guard_px}, box)
                ctx.disable(moderngl.BLEND)
            if level < top:
                self._render(self.downsample, scratch.levels[level + 1].sums_fbo,
                             current.sums, {**lens, "level": level})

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
        ctx.blend_equation = moderngl.FUNC_ADD
        self.disc_profile.use(location=DISC_PROFILE_UNIT)
        frame_values = {**view_uniforms(view), "disc_profile_table": DISC_PROFILE_UNIT}
        segments = [(0, count, False)] if slabs is None else slabs.segments(count)
        if slabs is not None:
            # A slab's pinhole image: the same splats set up without CoC blur (peak opacity,
            # sharp kernel), over the band its discs reach the view from.
            guard = slabs.guard_px
            banded = guard_banded(pinhole_of(view), guard)
            banded_values = {**view_uniforms(banded), "disc_profile_table": DISC_PROFILE_UNIT}
            scratch = self._slab_target(size, guard)
        turn, after_slab = 0, False  # the scratch this slab takes; the segment before it
        for index, (first, n, summed) in enumerate(segments):
            span = [SetupSpan(first, n, DEFAULT_MATERIAL)]  # captures: no facing, no shading
            if not summed:
                after_slab = False
                setup.run(geometry, view, span)
                target.fbo.use()
                ctx.enable(moderngl.BLEND)
                ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
                setup.draw_quads(self.program, frame_values)
                continue
            setup.run(geometry, banded, span)
            scratch.pinhole_fbos[turn].use()
            scratch.pinhole_fbos[turn].clear(0.0, 0.0, 0.0, 0.0)
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
            setup.draw_quads(self.program, banded_values)
            box = _gather_box(slabs, index, view)
            self._blur_slab(scratch, turn, after_slab, float(slabs.coc_px_max[index]), view,
                            guard, box)
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
            self._render(self.resolve, target.fbo,
                         (scratch.colors[turn], scratch.depth, scratch.colors[1 - turn]),
                         {"after_slab": after_slab}, box)
            turn, after_slab = 1 - turn, True
        target.fbo.use()
        # The background under the splats: colour weighted by 1 - A, the opacity A kept.
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = (moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE, moderngl.ZERO, moderngl.ONE)
        set_uniforms(self.background, {"background": tuple(float(c) for c in background)})
        self._fullscreen[self.background].render(moderngl.TRIANGLES, vertices=3)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.disable(moderngl.BLEND)
        return target

    def release(self) -> None:
        for target in [*self._targets.values(), *self._slab_targets.values()]:
            target.release()
        self._targets, self._slab_targets = {}, {}
