"""The GL passes, one program per pass and variant. Each has a NumPy twin of the same name in
``dofsplat.reference`` (setup -> splat_setup, visibility -> visibility_pass, accumulation ->
accumulation_pass, resolve -> resolve_pass; the alpha composite of captures is in
``dofsplat.gl.alpha``)."""

from dataclasses import asdict, dataclass
from typing import NamedTuple

import moderngl
import numpy as np

from dofsplat.constants import (
    DISC_PROFILE_UNIT,
    EMPTY_DEPTH,
    KERNEL_CUTOFF_SIGMA,
    LAYER_BOUND_SIGMA,
    LENS_VISIBILITY_COVERAGE_UNIT,
    LENS_VISIBILITY_DEPTH_UNIT,
    MASK_TILE_PX,
    MASK_TILES_UNIT,
    MAX_LAYERS,
    SIGMA_PER_RADIUS,
    mask_finished_depth,
)
from dofsplat.disc_profile import disc_profile_table
from dofsplat.gl.geometry import MAX_BUFFER_BYTES, SplatGeometry
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.screen_splats import (
    FRAGMENT_INPUTS,
    QUAD_INPUTS,
    SETUP_FLOATS,
    SETUP_OUTPUTS,
    Material,
    ScreenSplats,
    model_material,
)
from dofsplat.view import View

#: The setup pass's output variable of each struct of setup outputs (shaders/setup_compact.geom).
SETUP_STRUCT_VARIABLES = {FRAGMENT_INPUTS: "setup_splat", QUAD_INPUTS: "setup_quad"}
#: What the setup pass captures by transform feedback: every setup output, in ScreenSplats order.
SETUP_VARYINGS = tuple(f"{SETUP_STRUCT_VARIABLES[o.struct]}.{o.name}" for o in SETUP_OUTPUTS)
#: Bytes of one splat's row of setup outputs (float32, interleaved).
SETUP_ROW_BYTES = 4 * SETUP_FLOATS
#: Rows of one setup buffer: below MAX_BUFFER_BYTES, like the splat records (llvmpipe fetches
#: attributes with 32-bit offsets), so a view of more splats sets them up into several.
SETUP_ROWS_PER_BUFFER = MAX_BUFFER_BYTES // SETUP_ROW_BYTES
#: The stages before the fragment shader of every pass that draws set-up splats.
QUAD_STAGES = {"vertex": "splat_quad.vert", "geometry": "splat_quad.geom"}


def view_uniforms(view: View) -> dict[str, object]:
    """Uniform values of a view, shared by every splat program."""
    return {
        "view_from_local": np.ascontiguousarray(view.view_from_local.T),  # GLSL is column-major
        "viewport_px": (float(view.width), float(view.height)),
        "eta": view.eta,
        "lens_shift": tuple(float(v) for v in view.lens_shift),
        "eye_local": tuple(float(v) for v in view.eye_local),
        "near_depth": view.near,
        "far_depth": view.far,
        "coc_per_inverse_depth": view.coc_per_inverse_depth,
        "inverse_focus": view.inverse_focus,
        "kappa": view.kappa,
        "disc_kernel": view.disc_kernel,
        "prefilter_variance": view.prefilter_variance,
        "depth_range_scale": view.depth_range_scale,
        "shading": view.shading,
        "ambient": view.ambient,
        "light_count": int(np.count_nonzero(view.light_color.any(axis=1))),
        "light_vector": view.light_vector,
        "light_color": view.light_color,
        "depth_scale": view.depth_scale,
        "alpha_compositing": view.alpha_compositing,
    }


class SetupSpan(NamedTuple):
    """Positions first .. first + count - 1 of the draw list (or of the records) set up with one
    model's material."""

    first: int
    count: int
    material: Material


def model_spans(ranges) -> list[SetupSpan]:
    """The spans of a draw list's (or a splat set's) model ranges."""
    return [SetupSpan(r.first, r.count, model_material(r.model)) for r in ranges]


class SetupPass:
    """The setup stage (splat.vert) of one view, run once for every pass that draws its splats:
    transform feedback writes each splat's row of setup outputs (SETUP_VARYINGS) into GPU
    buffers, the culled splats compacted away (setup_compact.geom) in draw-list order. The
    visibility, accumulation and alpha passes then draw one quad per row, a point that
    splat_quad.geom expands (``draw_quads``). The buffers are kept and grown across views."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.program = load_program(ctx, vertex="splat.vert", geometry="setup_compact.geom",
                                    varyings=SETUP_VARYINGS)
        self.query = ctx.query(primitives=True)
        # Draw calls need a complete framebuffer bound, even with nothing rasterised.
        self.framebuffer = ctx.simple_framebuffer((1, 1))
        self.buffers: list[moderngl.Buffer] = []
        self.counts: list[int] = []  # rows the last run wrote into each buffer
        self._arrays: dict[tuple[int, int], moderngl.VertexArray] = {}

    def _reserve(self, rows: int) -> None:
        """Buffers that hold at least ``rows`` rows (the ones there, when large enough)."""
        capacity = sum(b.size for b in self.buffers) // SETUP_ROW_BYTES
        if capacity >= rows and self.buffers:
            return
        self.release()
        sizes = [min(SETUP_ROWS_PER_BUFFER, rows - start)
                 for start in range(0, max(rows, 1), SETUP_ROWS_PER_BUFFER)]
        self.buffers = [self.ctx.buffer(reserve=max(n, 1) * SETUP_ROW_BYTES) for n in sizes]

    def run(self, geometry: SplatGeometry, view: View, spans: list[SetupSpan],
            indexed: bool = True, keep_culled: bool = False) -> None:
        """Set up the draw list's splats (``indexed``; else the records themselves) of each span
        into the buffers, in order; ``keep_culled`` keeps a row for every splat."""
        self._reserve(sum(s.count for s in spans))
        self.counts = [0] * len(self.buffers)
        set_uniforms(self.program, {**view_uniforms(view), "keep_culled": keep_culled})
        geometry.bind_sh(self.program)
        self.framebuffer.use()
        target = 0
        for span in spans:
            set_uniforms(self.program, asdict(span.material))
            for chunk, first, count in geometry.pieces(span.first, span.count, indexed):
                vao = geometry.vertex_array(self.program, chunk, indexed)
                start, end = first, first + count
                while start < end:
                    space = self.buffers[target].size // SETUP_ROW_BYTES - self.counts[target]
                    if space == 0:
                        target += 1
                        continue
                    n = min(space, end - start)
                    with self.query:
                        vao.transform(self.buffers[target], moderngl.POINTS, vertices=n,
                                      first=start,
                                      buffer_offset=self.counts[target] * SETUP_ROW_BYTES)
                    self.counts[target] += self.query.primitives
                    start += n

    def read(self) -> ScreenSplats:
        """The rows the last run wrote, in order."""
        rows = [np.frombuffer(b.read(size=n * SETUP_ROW_BYTES), np.float32)
                for b, n in zip(self.buffers, self.counts, strict=True) if n]
        flat = np.concatenate(rows) if rows else np.empty(0, np.float32)
        return ScreenSplats.from_rows(flat.reshape(-1, SETUP_FLOATS))

    def draw_quads(self, program: moderngl.Program, frame_values: dict,
                   reach_sigmas: float = KERNEL_CUTOFF_SIGMA) -> None:
        """Draw the quad of every row the last run wrote with ``program`` (splat_quad.vert),
        bounding the fragments out to ``reach_sigmas`` kernel sigmas beyond the CoC disc (no
        more than the setup's bound, KERNEL_CUTOFF_SIGMA): a pass that keeps only nearer
        fragments rasterises only those."""
        set_uniforms(program, {**frame_values, "quad_reach_sigmas": reach_sigmas})
        for k, count in enumerate(self.counts):
            if count:
                self._vertex_array(program, k).render(moderngl.POINTS, vertices=count)

    def _vertex_array(self, program: moderngl.Program, k: int) -> moderngl.VertexArray:
        key = (id(program), k)
        if key not in self._arrays:
            # The setup outputs the program reads as attributes (in_ + the name), the others
            # skipped: one point per row.
            layout, attributes = [], []
            for output in SETUP_OUTPUTS:
                name = f"in_{output.name}"
                if name in program:
                    layout.append(f"{output.width}f")
                    attributes.append(name)
                else:
                    layout.append(f"{4 * output.width}x")
            self._arrays[key] = self.ctx.vertex_array(
                program, [(self.buffers[k], " ".join(layout), *attributes)])
        return self._arrays[key]

    def release(self) -> None:
        """Free the buffers (the program stays); the next run makes them again."""
        for obj in (*self._arrays.values(), *self.buffers):
            obj.release()
        self._arrays, self.buffers, self.counts = {}, [], []


@dataclass
class LayerTarget:
    depth: moderngl.Texture  # R32F: the visibility bound, view depth / depth_scale
    color_weight: moderngl.Texture  # (sum rho c, sum rho), RGBA32F or RGBA16F
    depth_opacity_range: moderngl.Texture  # RGBA32F (sum rho z, sum rho opacity,
    #                         sum rho merge range, sum rho): what the resolve's structure rests on
    visibility_fbo: moderngl.Framebuffer  # the bound and the shared farthest near ends, masked
    bound_fbo: moderngl.Framebuffer  # the bound alone, masked: a pass with no other after it


#: render.accumulation_precision -> dtype of the (sum rho c, sum rho) targets. The other layer
#: targets stay float32 whatever the setting: float16's 11-bit significand would put a mean depth
#: off by ~5e-4 of itself (1 mm at 2 m), comparable to the same-surface ranges that decide which
#: layers are one surface.
COLOR_WEIGHT_DTYPES = {"float32": "f4", "float16": "f2"}


class LayerTargets:
    """Render targets of up to MAX_LAYERS layers at one resolution and accumulation precision
    (a key of COLOR_WEIGHT_DTYPES), made on first use, the framebuffers that accumulate a
    group of consecutive layers at once, and what the visibility passes share: the farthest
    near ends of the one run last (visibility.frag), the peel mask (a depth texture,
    peel_mask.frag) attached to each layer's visibility framebuffer without depth writes, the
    mask's tiles (peel_tiles.frag), and the bounds of the group accumulated next, one layer's
    in each channel (layer_bounds.frag; made on first use)."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int],
                 precision: str = "float32") -> None:
        self.ctx, self.size, self.precision = ctx, size, precision
        self.layers: list[LayerTarget] = []
        self._groups: dict[tuple[int, int], moderngl.Framebuffer] = {}
        self.farthest_near_end = ctx.texture(size, 1, dtype="f4")
        self.mask = ctx.depth_texture(size)
        self.mask.compare_func = ""  # read as values by peel_tiles.frag
        self.mask_fbo = ctx.framebuffer(depth_attachment=self.mask)
        self.mask_tiles = ctx.texture(tuple(-(-n // MASK_TILE_PX) for n in size), 1, dtype="f4")
        self.mask_tiles_fbo = ctx.framebuffer([self.mask_tiles])
        for tex in (self.farthest_near_end, self.mask, self.mask_tiles):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._group_bounds: tuple[moderngl.Texture, moderngl.Framebuffer] | None = None

    def group_bounds(self) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        """The RGBA32F texture (and its framebuffer) of a group's gathered bounds."""
        if self._group_bounds is None:
            tex = self.ctx.texture(self.size, 4, dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._group_bounds = (tex, self.ctx.framebuffer([tex]))
        return self._group_bounds

    def __getitem__(self, i: int) -> LayerTarget:
        while len(self.layers) <= i:
            self.layers.append(self._make())
        return self.layers[i]

    def _make(self) -> LayerTarget:
        ctx, size = self.ctx, self.size
        # The bound is a float32 colour target (MIN blending), not a depth buffer: moderngl's
        # depth textures are 24-bit fixed point (see visibility.frag).
        bound = ctx.texture(size, 1, dtype="f4")
        cw = ctx.texture(size, 4, dtype=COLOR_WEIGHT_DTYPES[self.precision])
        dor = ctx.texture(size, 4, dtype="f4")
        for tex in (bound, cw, dor):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        fbos = [ctx.framebuffer(attachments, depth_attachment=self.mask)
                for attachments in ([bound, self.farthest_near_end], [bound])]
        for fbo in fbos:
            fbo.depth_mask = False  # the mask is tested, never written nor cleared here
        return LayerTarget(bound, cw, dor, *fbos)

    def accumulation_fbo(self, first: int, count: int) -> moderngl.Framebuffer:
        """Colour attachments (cw, dor) of layers first .. first + count - 1."""
        key = (first, count)
        if key not in self._groups:
            layers = [self[i] for i in range(first, first + count)]
            attachments = [t for layer in layers for t in (layer.color_weight,
                                                           layer.depth_opacity_range)]
            self._groups[key] = self.ctx.framebuffer(attachments)
        return self._groups[key]

    def release(self) -> None:
        for fbo in self._groups.values():
            fbo.release()
        for layer in self.layers:
            for obj in (layer.visibility_fbo, layer.bound_fbo, layer.depth, layer.color_weight,
                        layer.depth_opacity_range):
                obj.release()
        for obj in (self.mask_fbo, self.mask, self.mask_tiles_fbo, self.mask_tiles,
                    self.farthest_near_end, *(self._group_bounds or ())):
            obj.release()
        self.layers, self._groups, self._group_bounds = [], {}, None


class LayerPasses:
    """The visibility pass of one layer (and the peel mask after it) and the accumulation pass
    of a group of layers; the ``PEEL`` variants discard what the layer before them took.
    ``use_peel_mask`` False draws every visibility pass over the whole view (the same image:
    tests/test_peel_mask.py)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.use_peel_mask = True
        self.query = ctx.query(samples=True)
        self.programs: dict[tuple, moderngl.Program] = {}
        table = disc_profile_table()
        self.disc_profile = ctx.texture((table.shape[1], table.shape[0]), 1, table, dtype="f4")
        self.disc_profile.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.disc_profile.repeat_x = self.disc_profile.repeat_y = False
        self.mask_program = load_program(ctx, vertex="fullscreen.vert",
                                         fragment="peel_mask.frag")
        self.tiles_program = load_program(ctx, vertex="fullscreen.vert",
                                          fragment="peel_tiles.frag")
        self.mask_vao = ctx.vertex_array(self.mask_program, [])
        self.tiles_vao = ctx.vertex_array(self.tiles_program, [])
        self._bounds_arrays: dict[int, moderngl.VertexArray] = {}

    def _program(self, fragment: str, peel: bool, layers_per_pass: int = 0,
                 lens_visibility: bool = False, bounding_only: bool = False) -> moderngl.Program:
        key = (fragment, peel, layers_per_pass, lens_visibility, bounding_only)
        if key not in self.programs:
            defines = {"PEEL": 1} if peel else {}
            if layers_per_pass:
                defines["LAYERS_PER_PASS"] = layers_per_pass
            if lens_visibility:
                defines["LENS_VISIBILITY"] = 1
            if bounding_only:
                defines["BOUNDING_FRAGMENTS_ONLY"] = 1
            self.programs[key] = load_program(
                self.ctx, fragment=fragment, defines=defines, **QUAD_STAGES)
        return self.programs[key]

    def visibility(self, targets: LayerTargets, i: int, setup: SetupPass, frame_values: dict,
                   bound_by_discs_only: bool, followed: bool) -> int:
        """Writes layer i's bound and, where another visibility pass may follow (``followed``),
        the farthest near ends and the peel mask for it; returns the number of samples that
        passed (0: empty). After the first layer the quads are drawn only where the mask is
        open: per quad against its tiles (splat_quad.vert), per pixel by the depth test,
        before the fragment shader runs."""
        ctx = self.ctx
        target = targets[i]
        masked = i > 0 and self.use_peel_mask
        program = self._program("visibility.frag", i > 0)
        fbo = target.visibility_fbo if followed else target.bound_fbo
        fbo.use()
        fbo.clear(EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH)
        if masked:
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.MIN  # the nearest far end, the farthest near end
        if i > 0:
            targets[i - 1].depth.use(location=0)
        targets.mask_tiles.use(location=MASK_TILES_UNIT)
        set_uniforms(program, {"previous_layer_depth": 0,
                               "bound_by_discs_only": bound_by_discs_only,
                               "mask_test": masked, "mask_tiles": MASK_TILES_UNIT})
        reach = 1.0 / SIGMA_PER_RADIUS if bound_by_discs_only else LAYER_BOUND_SIGMA
        with self.query:
            setup.draw_quads(program, frame_values, reach)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        if followed:
            self._update_mask(targets, i)
        return self.query.samples

    def _update_mask(self, targets: LayerTargets, i: int) -> None:
        """The peel mask and its tiles after layer i's visibility pass (peel_mask.frag,
        peel_tiles.frag)."""
        ctx = self.ctx
        targets.mask_fbo.use()
        if i == 0:
            targets.mask_fbo.clear(depth=mask_finished_depth(0))
        ctx.enable(moderngl.DEPTH_TEST)
        # The first layer's mask replaces the clear; later ones write only where it is open.
        ctx.depth_func = "1" if i == 0 else "<="
        targets[i].depth.use(location=0)
        targets.farthest_near_end.use(location=1)
        set_uniforms(self.mask_program, {"layer_bound": 0, "farthest_near_end": 1,
                                         "finished_depth": mask_finished_depth(i)})
        self.mask_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.disable(moderngl.DEPTH_TEST)
        targets.mask_tiles_fbo.use()
        targets.mask.use(location=0)
        set_uniforms(self.tiles_program, {"peel_mask": 0})
        self.tiles_vao.render(moderngl.TRIANGLES, vertices=3)

    def _gather_bounds(self, targets: LayerTargets, first: int, count: int) -> moderngl.Texture:
        """Layers first .. first + count - 1's bounds in one texture, layer first + i's in
        channel i: a single layer's own, several gathered by layer_bounds.frag."""
        if count == 1:
            return targets[first].depth
        if count not in self._bounds_arrays:
            program = load_program(self.ctx, vertex="fullscreen.vert",
                                   fragment="layer_bounds.frag",
                                   defines={"LAYERS_PER_PASS": count})
            set_uniforms(program, {"layer_bound": np.arange(count, dtype=np.int32)})
            self._bounds_arrays[count] = self.ctx.vertex_array(program, [])
        texture, fbo = targets.group_bounds()
        fbo.use()
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        for i in range(count):
            targets[first + i].depth.use(location=i)
        self._bounds_arrays[count].render(moderngl.TRIANGLES, vertices=3)
        return texture

    def unbounded(self, target: LayerTarget) -> None:
        """A layer without a bound: it takes every fragment the layers before it did not."""
        target.visibility_fbo.clear(EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH)

    def accumulation(self, targets: LayerTargets, first: int, count: int, setup: SetupPass,
                     frame_values: dict, pinhole_front: LayerTarget | None = None,
                     bounding_only: bool = False) -> None:
        """Accumulate layers first .. first + count - 1 (bounded already) in one draw; with
        ``pinhole_front`` (LensVisibilityPass.pinhole_front_layer), each kernel weighted by
        its splat's lens visibility (lens_visibility.glsl)."""
        ctx = self.ctx
        program = self._program("accumulate.frag", first > 0, count, pinhole_front is not None,
                                bounding_only)
        bounds = self._gather_bounds(targets, first, count)
        fbo = targets.accumulation_fbo(first, count)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        bounds.use(location=0)
        if first > 0:
            targets[first - 1].depth.use(location=1)
        self.disc_profile.use(location=DISC_PROFILE_UNIT)
        if pinhole_front is not None:
            pinhole_front.color_weight.use(location=LENS_VISIBILITY_COVERAGE_UNIT)
            pinhole_front.depth_opacity_range.use(location=LENS_VISIBILITY_DEPTH_UNIT)
        set_uniforms(program, {"layer_bounds": 0, "previous_layer_depth": 1,
                               "disc_profile_table": DISC_PROFILE_UNIT,
                               "front_color_weight": LENS_VISIBILITY_COVERAGE_UNIT,
                               "front_depth_opacity_range": LENS_VISIBILITY_DEPTH_UNIT})
        setup.draw_quads(program, frame_values,
                         LAYER_BOUND_SIGMA if bounding_only else KERNEL_CUTOFF_SIGMA)
        ctx.disable(moderngl.BLEND)


class ResolvePass:
    """Normalise, merge and composite the layers into an RGBA32F image."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.program = load_program(ctx, vertex="fullscreen.vert", fragment="resolve.frag")
        self.vao = ctx.vertex_array(self.program, [])
        set_uniforms(self.program, {
            "layer_color_weight": np.arange(MAX_LAYERS, dtype=np.int32),
            "layer_depth_opacity_range": np.arange(MAX_LAYERS, 2 * MAX_LAYERS, dtype=np.int32),
        })
        self._targets: dict[tuple[int, int], tuple[moderngl.Texture, moderngl.Framebuffer]] = {}

    def has_target(self, size: tuple[int, int]) -> bool:
        return size in self._targets

    def target(self, size: tuple[int, int]) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        if size not in self._targets:
            tex = self.ctx.texture(size, 4, dtype="f4")
            try:
                self._targets[size] = (tex, self.ctx.framebuffer([tex]))
            except moderngl.Error:  # too large for the implementation
                tex.release()
                raise
        return self._targets[size]

    def run(self, layers: list[LayerTarget], size: tuple[int, int], background,
            single_layer_resolve: bool) -> moderngl.Texture:
        tex, fbo = self.target(size)
        fbo.use()
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        for i, layer in enumerate(layers):
            layer.color_weight.use(location=i)
            layer.depth_opacity_range.use(location=MAX_LAYERS + i)
        set_uniforms(self.program, {
            "layer_count": len(layers),
            "single_layer_resolve": single_layer_resolve,
            "background": tuple(float(c) for c in background),
        })
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        return tex


def read_texture(tex: moderngl.Texture) -> np.ndarray:
    """A float texture as a float32 (H, W, C) array, or (H, W) for one component, in GL
    orientation (row 0 at the bottom)."""
    w, h = tex.size
    shape = (h, w) if tex.components == 1 else (h, w, tex.components)
    dtype = np.float16 if tex.dtype == "f2" else np.float32
    return np.frombuffer(tex.read(), dtype).reshape(shape).astype(np.float32)
