"""The postfilter pass of method "postfilter" (DESIGN §5): the classic image-space DOF baseline.

A pinhole image plus its depth is blurred per pixel by the CoC of that depth, as a
scatter-as-gather with the usual depth rule against intensity leakage (``shaders/postfilter.frag``
explains the weights; NumPy twin: ``dofsplat.reference.postfilter.postfilter_pass``). It is the
method users would otherwise pick, so it is made a competent one, not a strawman: energy-conserving
disc weights with a soft edge, empty pixels as background at infinite depth, and tiled gather
windows so that a sharp region costs little and no CPU read-back is needed.

Four fullscreen stages, one program each: per-pixel (inverse depth, CoC radius) -> per-tile
largest radius -> per-tile gather window (the largest radius of any tile that can reach it) ->
the gather. The window only bounds each pixel's loop; the image equals that of one global window.
"""

import math

import moderngl

from dofsplat.constants import POSTFILTER_MAX_RADIUS_PX
from dofsplat.gl.alpha import AlphaTarget
from dofsplat.gl.passes import LayerTarget
from dofsplat.gl.shaders import load_program, set_uniforms
from dofsplat.scene.camera import Lens
from dofsplat.view import View

#: Side of the square tiles whose largest CoC bounds the gather window of their pixels. Small
#: tiles follow the CoC more closely; 16 px keeps the two tile stages negligible (GPU only).
POSTFILTER_TILE_PX = 16
#: Tiles (per axis) that a disc of the largest radius can reach across: the nearest pixel centres
#: of tiles n apart are (n - 1) * TILE + 1 px apart, and a disc reaches up to R + 1/2.
POSTFILTER_TILE_REACH = math.ceil((POSTFILTER_MAX_RADIUS_PX - 0.5) / POSTFILTER_TILE_PX)

_STAGES = ("STAGE_COC", "STAGE_TILE_MAX", "STAGE_TILE_WINDOW", "STAGE_GATHER")
# Texture units of the stages' inputs.
_UNITS = {"layer_color_weight": 0, "layer_depth_opacity_range": 1, "coc": 2, "tile_max": 3,
          "tile_window": 4, "source_image": 5}


class _Targets:
    """Intermediate and output textures of one image size, reused from frame to frame."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]) -> None:
        tiles = tuple(-(-n // POSTFILTER_TILE_PX) for n in size)
        self.coc = ctx.texture(size, 2, dtype="f4")
        self.tile_max = ctx.texture(tiles, 1, dtype="f4")
        self.tile_window = ctx.texture(tiles, 1, dtype="f4")
        self.image = ctx.texture(size, 4, dtype="f4")
        self.textures = (self.coc, self.tile_max, self.tile_window, self.image)
        for tex in self.textures:
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.framebuffers = tuple(ctx.framebuffer([tex]) for tex in self.textures)

    def release(self) -> None:
        for obj in (*self.framebuffers, *self.textures):
            obj.release()


class PostfilterPass:
    """Per-pixel CoC gather blur of a resolved pinhole image, by the first layer's depth."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        defines = {"POSTFILTER_TILE_PX": POSTFILTER_TILE_PX,
                   "POSTFILTER_TILE_REACH": POSTFILTER_TILE_REACH}
        self.programs = [
            load_program(ctx, vertex="fullscreen.vert", fragment="postfilter.frag",
                         defines={**defines, stage: 1})
            for stage in _STAGES
        ]
        self.vaos = [ctx.vertex_array(program, []) for program in self.programs]
        for program in self.programs:
            set_uniforms(program, _UNITS)
        self._targets: dict[tuple[int, int], _Targets] = {}

    def targets(self, size: tuple[int, int]) -> _Targets:
        if size not in self._targets:
            self._targets[size] = _Targets(self.ctx, size)
        return self._targets[size]

    def run(self, image: moderngl.Texture, layer: LayerTarget | AlphaTarget, view: View,
            lens: Lens) -> moderngl.Texture:
        """The blurred ``image`` (RGBA32F, same size; alpha blurred like the colour).

        The CoC comes from ``lens`` and the focal length ``view.eta``: the pinhole frame that
        rendered ``image`` has its own per-splat CoC switched off. View depth is the first
        layer's sum rho z / sum rho (or the alpha pass's sum T alpha z / A); pixels without a
        surface are background at infinity.
        """
        size = (view.width, view.height)
        targets = self.targets(size)
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        # Every input on its own unit, bound once: no stage samples the texture it renders to.
        for tex, name in ((layer.color_weight, "layer_color_weight"),
                          (layer.depth_opacity_range, "layer_depth_opacity_range"),
                          (targets.coc, "coc"), (targets.tile_max, "tile_max"),
                          (targets.tile_window, "tile_window"), (image, "source_image")):
            tex.use(location=_UNITS[name])
        set_uniforms(self.programs[0], {
            "coc_per_inverse_depth": view.eta * lens.aperture_radius,
            "inverse_focus": lens.inverse_focus,
        })
        for vao, fbo in zip(self.vaos, targets.framebuffers, strict=True):
            fbo.use()
            vao.render(moderngl.TRIANGLES, vertices=3)
        return targets.image

    def release(self) -> None:
        for targets in self._targets.values():
            targets.release()
        self._targets = {}
