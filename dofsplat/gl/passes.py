"""The GL passes, one program per pass and variant. Each has a NumPy twin of the same name in
``dofsplat.reference`` (setup -> splat_setup, visibility -> visibility_pass, accumulation ->
accumulation_pass, resolve -> resolve_pass)."""

from dataclasses import dataclass

import moderngl
import numpy as np

from dofsplat.constants import MAX_LAYERS
from dofsplat.frame import Frame
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.reference.setup import ScreenSplats
from dofsplat.scene import Model
from dofsplat.splats import SPLAT_FIELDS

SPLAT_FORMAT = " ".join(f"{width}f" for _, width in SPLAT_FIELDS)
SPLAT_ATTRIBUTES = tuple(f"in_{name}" for name, _ in SPLAT_FIELDS)

# The setup stage's outputs as captured by transform feedback, in ScreenSplats order.
SETUP_VARYINGS = (
    ("center_px", 2),
    ("screen_covariance", 3),
    ("conic", 3),
    ("amplitude", 1),
    ("half_extent_px", 2),
    ("color", 3),
    ("opacity", 1),
    ("view_depth", 1),
    ("depth_range", 1),
    ("eye_position", 3),
    ("eye_axis_u", 3),
    ("eye_axis_v", 3),
    ("coc_radius_px", 1),
    ("visible", 1),
)


def frame_uniforms(frame: Frame) -> dict[str, object]:
    """Uniform values of a view, shared by every splat program."""
    return {
        "view_from_local": np.ascontiguousarray(frame.view_from_local.T),  # GLSL is column-major
        "viewport_px": (float(frame.width), float(frame.height)),
        "eta": frame.eta,
        "lens_shift": tuple(float(v) for v in frame.lens_shift),
        "eye_local": tuple(float(v) for v in frame.eye_local),
        "near_depth": frame.near,
        "far_depth": frame.far,
        "coc_per_inverse_depth": frame.coc_per_inverse_depth,
        "inverse_focus": frame.inverse_focus,
        "kappa": frame.kappa,
        "prefilter_variance": frame.prefilter_variance,
        "shading": frame.shading,
        "ambient": frame.ambient,
        "light_count": int(np.count_nonzero(frame.light_color.any(axis=1))),
        "light_vector": frame.light_vector,
        "light_color": frame.light_color,
        "depth_scale": frame.depth_scale,
    }


def material_uniforms(model: Model) -> dict[str, object]:
    return {"two_sided": model.two_sided, "specular": model.specular, "shininess": model.shininess}


class SplatGeometry:
    """The scene's splat records (every LOD level), resident on the GPU, and the per-frame index
    buffer of the records a view draws: a frame uploads only the indices."""

    def __init__(self, ctx: moderngl.Context, records: np.ndarray) -> None:
        self.ctx = ctx
        self.count = len(records)
        # A zero-size buffer is invalid in GL: keep one dummy record for empty scenes.
        data = records.tobytes() if self.count else bytes(records.dtype.itemsize)
        self.buffer = ctx.buffer(data)
        self.index_buffer = ctx.buffer(reserve=4 * max(self.count, 1))
        self._arrays: dict[tuple[int, bool], moderngl.VertexArray] = {}

    def set_indices(self, indices: np.ndarray) -> None:
        self.index_buffer.write(np.ascontiguousarray(indices, np.uint32).tobytes())

    def vertex_array(self, program: moderngl.Program, indexed: bool = True):
        key = (id(program), indexed)
        if key not in self._arrays:
            self._arrays[key] = self.ctx.vertex_array(
                program, [(self.buffer, SPLAT_FORMAT, *SPLAT_ATTRIBUTES)],
                index_buffer=self.index_buffer if indexed else None, index_element_size=4,
                skip_errors=True,
            )
        return self._arrays[key]

    def release(self) -> None:
        for vao in self._arrays.values():
            vao.release()
        self.buffer.release()
        self.index_buffer.release()


def draw_splats(program, geometry: SplatGeometry, frame_values: dict, ranges) -> None:
    """Draw every model's share of the index buffer with its material uniforms."""
    set_uniforms(program, frame_values)
    vao = geometry.vertex_array(program)
    for r in ranges:
        if r.count:
            set_uniforms(program, material_uniforms(r.model))
            vao.render(moderngl.POINTS, vertices=r.count, first=r.first)


class SetupPass:
    """Runs the setup stage alone and captures its per-splat outputs (transform feedback)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        names = tuple(f"vs_{name}" for name, _ in SETUP_VARYINGS)
        self.program = load_program(ctx, vertex="splat.vert", varyings=names)
        # Draw calls need a complete framebuffer bound, even with nothing rasterised.
        self.framebuffer = ctx.simple_framebuffer((1, 1))

    def run(self, geometry: SplatGeometry, frame: Frame, ranges) -> ScreenSplats:
        floats = sum(w for _, w in SETUP_VARYINGS)
        out = self.ctx.buffer(reserve=max(geometry.count, 1) * floats * 4)
        set_uniforms(self.program, frame_uniforms(frame))
        self.framebuffer.use()
        vao = geometry.vertex_array(self.program, indexed=False)
        for r in ranges:
            set_uniforms(self.program, material_uniforms(r.model))
            vao.transform(out, moderngl.POINTS, vertices=r.count, first=r.first,
                          buffer_offset=r.first * floats * 4)
        rows = np.frombuffer(out.read(), np.float32).reshape(-1, floats)[: geometry.count]
        out.release()
        fields, col = {}, 0
        for name, width in SETUP_VARYINGS:
            block = rows[:, col : col + width].astype(np.float64)
            fields[name] = block[:, 0] if width == 1 else block
            col += width
        fields["visible"] = fields["visible"] > 0.5
        return ScreenSplats(**fields)


@dataclass
class LayerTarget:
    depth: moderngl.Texture  # the visibility bound, view depth / depth_scale
    color_weight: moderngl.Texture  # (sum rho c, sum rho)
    depth_opacity_range: moderngl.Texture  # (sum rho z, sum rho opacity, sum rho range, 0)
    visibility_fbo: moderngl.Framebuffer


class LayerTargets:
    """Render targets of up to MAX_LAYERS layers at one resolution, made on first use, and the
    framebuffers that accumulate a group of consecutive layers at once."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        self.ctx, self.size = ctx, size
        self.layers: list[LayerTarget] = []
        self._groups: dict[tuple[int, int], moderngl.Framebuffer] = {}

    def __getitem__(self, i: int) -> LayerTarget:
        while len(self.layers) <= i:
            self.layers.append(self._make())
        return self.layers[i]

    def _make(self) -> LayerTarget:
        ctx, size = self.ctx, self.size
        depth = ctx.depth_texture(size)
        depth.compare_func = ""  # sampled as plain floats by the later passes
        cw = ctx.texture(size, 4, dtype="f4")
        dor = ctx.texture(size, 4, dtype="f4")
        for tex in (depth, cw, dor):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return LayerTarget(depth, cw, dor, ctx.framebuffer(depth_attachment=depth))

    def accumulation_fbo(self, first: int, count: int) -> moderngl.Framebuffer:
        """Colour attachments (cw, dor) of layers first .. first + count - 1; a group of one
        layer also gets its bound as the depth attachment, for the depth test."""
        key = (first, count)
        if key not in self._groups:
            layers = [self[i] for i in range(first, first + count)]
            attachments = [t for layer in layers for t in (layer.color_weight,
                                                           layer.depth_opacity_range)]
            depth = layers[0].depth if count == 1 else None
            fbo = self.ctx.framebuffer(attachments, depth)
            fbo.depth_mask = False  # the bound is tested, never written
            self._groups[key] = fbo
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
        target.visibility_fbo.clear(depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND)
        ctx.depth_func = "<"
        if previous is not None:
            previous.depth.use(location=0)
        set_uniforms(program, {"previous_layer_depth": 0,
                               "bound_by_discs_only": bound_by_discs_only})
        with self.query:
            draw_splats(program, geometry, frame_values, ranges)
        return self.query.samples

    def accumulation(self, targets: LayerTargets, first: int, count: int,
                     geometry: SplatGeometry, frame_values: dict, ranges) -> None:
        """Accumulate layers first .. first + count - 1 (bounded already) in one draw."""
        ctx = self.ctx
        program = self._program("accumulate.frag", first > 0, count)
        fbo = targets.accumulation_fbo(first, count)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        if count == 1:
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<="
        else:
            ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        for i in range(count if count > 1 else 0):  # a single layer uses the depth test
            targets[first + i].depth.use(location=i)
        if first > 0:
            targets[first - 1].depth.use(location=count)
        set_uniforms(program, {"layer_bound": np.arange(count, dtype=np.int32),
                               "previous_layer_depth": count})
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

    def target(self, size: tuple[int, int]) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        if size not in self._targets:
            tex = self.ctx.texture(size, 4, dtype="f4")
            self._targets[size] = (tex, self.ctx.framebuffer([tex]))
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


def read_texture(tex: moderngl.Texture, components: int = 4) -> np.ndarray:
    """A float texture as an (H, W, C) array in GL orientation (row 0 at the bottom)."""
    w, h = tex.size
    if tex.depth:
        return np.frombuffer(tex.read(), np.float32).reshape(h, w)
    return np.frombuffer(tex.read(), np.float32).reshape(h, w, components)
