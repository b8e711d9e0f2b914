"""The GL passes, one program per pass and variant. Each has a NumPy twin of the same name in
``dofsplat.reference`` (setup -> splat_setup, visibility -> visibility_pass, accumulation ->
accumulation_pass, resolve -> resolve_pass; the alpha composite of captures is in
``dofsplat.gl.alpha``)."""

from dataclasses import asdict, dataclass

import moderngl
import numpy as np

from dofsplat.constants import (
    DISC_PROFILE_UNIT,
    EMPTY_DEPTH,
    MAX_LAYERS,
)
from dofsplat.disc_profile import disc_profile_table
from dofsplat.gl.geometry import MAX_BUFFER_BYTES, SplatGeometry
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.scene import Model
from dofsplat.screen_splats import (
    FRAGMENT_INPUTS,
    QUAD_INPUTS,
    SETUP_FLOATS,
    SETUP_OUTPUTS,
    ScreenSplats,
    model_material,
)
from dofsplat.view import View

#: splat.vert's output variable of each struct of setup outputs (shaders/screen_splat.glsl).
SETUP_STRUCT_VARIABLES = {FRAGMENT_INPUTS: "vs_splat", QUAD_INPUTS: "vs_quad"}
#: What the setup pass captures by transform feedback: every setup output, in ScreenSplats order.
SETUP_VARYINGS = tuple(f"{SETUP_STRUCT_VARIABLES[o.struct]}.{o.name}" for o in SETUP_OUTPUTS)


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


def material_uniforms(model: Model) -> dict[str, object]:
    """Uniform values of a model's Material (the uniforms are named as its fields)."""
    return asdict(model_material(model))


def draw_splats(program, geometry: SplatGeometry, frame_values: dict, ranges) -> None:
    """Draw every model's share of the draw list with its material uniforms."""
    set_uniforms(program, frame_values)
    geometry.bind_sh(program)
    for r in ranges:
        if r.count:
            set_uniforms(program, material_uniforms(r.model))
            for chunk, first, count in geometry.pieces(r.first, r.count):
                geometry.vertex_array(program, chunk).render(moderngl.POINTS, vertices=count,
                                                             first=first)


class SetupPass:
    """Runs the setup stage alone and captures its per-splat outputs (transform feedback)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.program = load_program(ctx, vertex="splat.vert", varyings=SETUP_VARYINGS)
        # Draw calls need a complete framebuffer bound, even with nothing rasterised.
        self.framebuffer = ctx.simple_framebuffer((1, 1))

    def run(self, geometry: SplatGeometry, view: View, ranges) -> ScreenSplats:
        row_bytes = SETUP_FLOATS * 4
        # The captured outputs go through one buffer below MAX_BUFFER_BYTES, batch by batch.
        per_batch = min(max(geometry.count, 1), MAX_BUFFER_BYTES // row_bytes)
        out = self.ctx.buffer(reserve=per_batch * row_bytes)
        rows = np.empty((geometry.count, SETUP_FLOATS), np.float32)
        set_uniforms(self.program, view_uniforms(view))
        geometry.bind_sh(self.program)
        self.framebuffer.use()
        for r in ranges:
            set_uniforms(self.program, material_uniforms(r.model))
            for chunk, first, count in geometry.pieces(r.first, r.count, indexed=False):
                vao = geometry.vertex_array(self.program, chunk, indexed=False)
                for start in range(first, first + count, per_batch):
                    n = min(per_batch, first + count - start)
                    vao.transform(out, moderngl.POINTS, vertices=n, first=start)
                    row = geometry.record_bounds[chunk] + start
                    rows[row:row + n] = np.frombuffer(out.read(size=n * row_bytes),
                                                      np.float32).reshape(n, SETUP_FLOATS)
        out.release()
        return ScreenSplats.from_rows(rows)


@dataclass
class LayerTarget:
    depth: moderngl.Texture  # R32F: the visibility bound, view depth / depth_scale
    color_weight: moderngl.Texture  # (sum rho c, sum rho), RGBA32F or RGBA16F
    depth_opacity_range: moderngl.Texture  # RGBA32F (sum rho z, sum rho opacity,
    #                         sum rho merge range, sum rho): what the resolve's structure rests on
    visibility_fbo: moderngl.Framebuffer


#: render.accumulation_precision -> dtype of the (sum rho c, sum rho) targets. The other layer
#: targets stay float32 whatever the setting: float16's 11-bit significand would put a mean depth
#: off by ~5e-4 of itself (1 mm at 2 m), comparable to the same-surface ranges that decide which
#: layers are one surface.
COLOR_WEIGHT_DTYPES = {"float32": "f4", "float16": "f2"}


class LayerTargets:
    """Render targets of up to MAX_LAYERS layers at one resolution and accumulation precision
    (a key of COLOR_WEIGHT_DTYPES), made on first use, and the framebuffers that accumulate a
    group of consecutive layers at once."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int],
                 precision: str = "float32") -> None:
        self.ctx, self.size, self.precision = ctx, size, precision
        self.layers: list[LayerTarget] = []
        self._groups: dict[tuple[int, int], moderngl.Framebuffer] = {}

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
        return LayerTarget(bound, cw, dor, ctx.framebuffer([bound]))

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
            for obj in (layer.visibility_fbo, layer.depth, layer.color_weight,
                        layer.depth_opacity_range):
                obj.release()
        self.layers, self._groups = [], {}


class LayerPasses:
    """The visibility pass of one layer and the accumulation pass of a group of layers; the
    ``PEEL`` variants discard what the layer before them took."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.query = ctx.query(samples=True)
        self.programs: dict[tuple, moderngl.Program] = {}
        table = disc_profile_table()
        self.disc_profile = ctx.texture((table.shape[1], table.shape[0]), 1, table, dtype="f4")
        self.disc_profile.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.disc_profile.repeat_x = self.disc_profile.repeat_y = False

    def _program(self, fragment: str, peel: bool, layers_per_pass: int = 0) -> moderngl.Program:
        key = (fragment, peel, layers_per_pass)
        if key not in self.programs:
            defines = {"PEEL": 1} if peel else {}
            if layers_per_pass:
                defines["LAYERS_PER_PASS"] = layers_per_pass
            self.programs[key] = load_program(
                self.ctx, vertex="splat.vert", geometry="splat.geom", fragment=fragment,
                defines=defines,
            )
        return self.programs[key]

    def visibility(self, target: LayerTarget, previous: LayerTarget | None,
                   geometry: SplatGeometry, frame_values: dict, ranges,
                   bound_by_discs_only: bool) -> int:
        """Writes the layer's bound; returns the number of samples that passed (0: empty)."""
        ctx = self.ctx
        program = self._program("visibility.frag", previous is not None)
        target.visibility_fbo.use()
        target.visibility_fbo.clear(EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH)
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.MIN  # the nearest far end per pixel
        if previous is not None:
            previous.depth.use(location=0)
        set_uniforms(program, {"previous_layer_depth": 0,
                               "bound_by_discs_only": bound_by_discs_only})
        with self.query:
            draw_splats(program, geometry, frame_values, ranges)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.disable(moderngl.BLEND)
        return self.query.samples

    def unbounded(self, target: LayerTarget) -> None:
        """A layer without a bound: it takes every fragment the layers before it did not."""
        target.visibility_fbo.clear(EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH, EMPTY_DEPTH)

    def accumulation(self, targets: LayerTargets, first: int, count: int,
                     geometry: SplatGeometry, frame_values: dict, ranges) -> None:
        """Accumulate layers first .. first + count - 1 (bounded already) in one draw."""
        ctx = self.ctx
        program = self._program("accumulate.frag", first > 0, count)
        fbo = targets.accumulation_fbo(first, count)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        for i in range(count):
            targets[first + i].depth.use(location=i)
        if first > 0:
            targets[first - 1].depth.use(location=count)
        self.disc_profile.use(location=DISC_PROFILE_UNIT)
        set_uniforms(program, {"layer_bound": np.arange(count, dtype=np.int32),
                               "previous_layer_depth": count,
                               "disc_profile_table": DISC_PROFILE_UNIT})
        draw_splats(program, geometry, frame_values, ranges)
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
