"""The GPU renderer: a reusable context with the scene's splats resident on it.

Per view: (a blurred view: its pinhole front layer, which weights hidden splats by their
visibility from the lens) -> (for each layer: visibility -> accumulation) -> resolve, or in
alpha compositing (captures) the draw list sorted by depth on the CPU -> one alpha pass.
Methods: "splat" renders the centre view with per-splat CoC blur; "accum" averages sheared
pinhole lens-sample views (the ground truth); "postfilter" is the pinhole view blurred in image
space (the baseline).
"""

import statistics
import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from dofsplat import progress
from dofsplat.constants import EMPTY_COVERAGE, LAYERS_PER_PASS
from dofsplat.errors import DofsplatError
from dofsplat.gl.alpha import AlphaPass, AlphaTarget
from dofsplat.gl.context import create_headless_context, gl_renderer, on_own_context
from dofsplat.gl.geometry import SplatGeometry
from dofsplat.gl.lens_visibility import LensVisibilityPass
from dofsplat.gl.limits import LAYERS_SHARED_BYTES, RESOLVE_BYTES, check_frame_fits, layer_bytes
from dofsplat.gl.passes import (
    LayerPasses,
    LayerTarget,
    LayerTargets,
    ResolvePass,
    SetupPass,
    model_spans,
    read_texture,
    view_uniforms,
)
from dofsplat.gl.postfilter import PostfilterPass
from dofsplat.pipeline import (
    DrawList,
    alpha_slabs,
    depth_order,
    draw_list,
    layer_budget,
    method_views,
    pinhole_front_view,
    unbounded_last_layer,
    uses_lens_visibility,
)
from dofsplat.scene import Scene
from dofsplat.scene.camera import depth_extent_in_view, max_coc_radius_px
from dofsplat.screen_splats import ScreenSplats
from dofsplat.splats import SplatSet, scene_splats
from dofsplat.view import View


@dataclass
class ViewLayers:
    """Per-layer read-backs of one view (GL orientation), for tests against the reference."""

    layer_depths: list[np.ndarray] = field(default_factory=list)
    color_weights: list[np.ndarray] = field(default_factory=list)
    depth_opacity_ranges: list[np.ndarray] = field(default_factory=list)
    #: The peel mask (constants MASK_*) and its tiles, as the last visibility pass followed by
    #: another left them (None: the view has one such pass or none)
    peel_mask: np.ndarray | None = None
    peel_mask_tiles: np.ndarray | None = None
    image: np.ndarray | None = None


class Renderer:
    """Renders scenes on one GL context, keeping programs, targets and uploaded splats.

    ``ctx`` may be an existing context (the viewer's window); by default a headless EGL one is
    made. Uploaded splats are reused while the scene's models are the same objects, so changing
    the camera, lens or settings (``dofsplat.scene.config.apply_overrides``) costs no upload.
    """

    def __init__(self, ctx: moderngl.Context | None = None) -> None:
        self.ctx = ctx or create_headless_context()
        self.gl_renderer = gl_renderer(self.ctx)
        self.layer_passes = LayerPasses(self.ctx)
        self.resolve_pass = ResolvePass(self.ctx)
        self._alpha_pass: AlphaPass | None = None  # made for the first capture (alpha) view
        self._sort_ms = 0.0  # the alpha views' depth sorts of the frame rendered last
        self.setup_pass = SetupPass(self.ctx)
        self.lens_visibility_pass = LensVisibilityPass(self.ctx, self.layer_passes)
        self._postfilter_pass: PostfilterPass | None = None
        self._targets: LayerTargets | None = None
        self._scene_key: tuple | None = None
        self._splat_set: SplatSet | None = None
        self._geometry: SplatGeometry | None = None
        self._last_draw: DrawList | None = None
        #: (key, (nearest, farthest)): the last stats' depth extent of the surfels in view, kept
        #: for the same camera pose and image until another scene is uploaded (the viewer's
        #: focus and aperture sliders change neither; the pass over 10^7 surfels took 0.9 s a
        #: frame)
        self._depth_extent: tuple[tuple, tuple[float, float]] | None = None
        self._level0_indices_uploaded = False  # the index buffer holds level 0 as drawn now
        self.stats: dict[str, object] = {}

    # --- resources ---------------------------------------------------------------------------
    def _upload(self, scene: Scene) -> SplatSet:
        key = (scene.render.lod, *(id(m) for m in scene.models),
               *(id(m.surfels) for m in scene.models), *(id(m.capture) for m in scene.models))
        if key != self._scene_key:
            if self._geometry is not None:
                self._geometry.release()
            # The old splats go before the new ones are built (peak memory).
            self._geometry = self._splat_set = self._last_draw = self._depth_extent = None
            self._splat_set = scene_splats(scene)
            self._level0_indices_uploaded = False
            self._geometry = SplatGeometry(self.ctx, self._splat_set.splats,
                                           sh=self._splat_set.sh)
            self._scene_key = key
        return self._splat_set

    def _layer_targets(self, size: tuple[int, int], precision: str) -> LayerTargets:
        current = self._targets
        if current is None or (current.size, current.precision) != (size, precision):
            if current is not None:
                self._targets.release()
            self._targets = LayerTargets(self.ctx, size, precision)
        return self._targets

    # --- one view ----------------------------------------------------------------------------
    def _render_alpha_view(self, scene: Scene, view: View):
        """Sort the draw list by depth (CPU, timed into ``_sort_ms``, with a blurred view's
        depth slabs), composite it. Returns the alpha pass's targets and 1 (its one "layer")."""
        splat_set = self._upload(scene)
        if self._geometry.chunks > 1:
            raise DofsplatError(f"alpha compositing of {len(splat_set)} splats: the records "
                                "exceed one GL buffer, whose single draw keeps the depth order")
        start = time.perf_counter()
        draw = draw_list(splat_set, view)
        order = depth_order(splat_set, draw.indices, view)
        slabs = alpha_slabs(splat_set, order, view) if view.blurred else None
        self._sort_ms += 1e3 * (time.perf_counter() - start)
        # What the view drew (its count for the stats), in drawing order.
        self._last_draw = DrawList(order, draw.ranges, [len(order)])
        self._geometry.set_indices(order)
        self._level0_indices_uploaded = False  # the index buffer holds a sorted list now
        if self._alpha_pass is None:
            self._alpha_pass = AlphaPass(self.ctx, self.layer_passes.disc_profile)
        target = self._alpha_pass.run(self.setup_pass, self._geometry, view, len(order),
                                      scene.render.background, slabs)
        return target, 1

    def _render_view(self, scene: Scene, view: View, keep: ViewLayers | None = None):
        """Peel layers until the budget is spent or one is empty; resolve (or, in alpha
        compositing, sort and composite). Returns the resolved texture and the number of layers
        used."""
        if view.alpha_compositing:
            target, layers = self._render_alpha_view(scene, view)
            if keep is not None:
                keep.image = read_texture(target.image)
            return target.image, layers
        splat_set = self._upload(scene)
        pinhole_front = None
        if uses_lens_visibility(scene, view.blurred):
            pinhole_front = self._pinhole_front_layer(splat_set, view)
        # Level 0 is the same list in every view without LOD (all lens samples of "accum"):
        # upload it once per splat set rather than once per view.
        if view.lod_bias is not None or not self._level0_indices_uploaded:
            self._last_draw = draw_list(splat_set, view)
            self._geometry.set_indices(self._last_draw.indices)
            self._level0_indices_uploaded = view.lod_bias is None
        self.setup_pass.run(self._geometry, view, model_spans(self._last_draw.ranges))
        size = (view.width, view.height)
        targets = self._layer_targets(size, scene.render.accumulation_precision)
        values = view_uniforms(view)
        budget = layer_budget(scene, view.blurred)
        unbounded = unbounded_last_layer(scene)
        bounded = budget - 1 if unbounded else budget  # the layers with a visibility pass
        used: list[LayerTarget] = []
        for i in range(budget):  # bound the layers front to back until one is empty ...
            target = targets[i]
            if i == bounded:
                self.layer_passes.unbounded(target)
                used.append(target)
                break
            passed = self.layer_passes.visibility(targets, i, self.setup_pass, values,
                                                  budget == 1, followed=i < bounded - 1)
            if passed == 0:
                break
            used.append(target)
        for first in range(0, len(used), LAYERS_PER_PASS):  # ... then accumulate them
            count = min(LAYERS_PER_PASS, len(used) - first)
            self.layer_passes.accumulation(targets, first, count, self.setup_pass, values,
                                           pinhole_front)
        image = self.resolve_pass.run(used, size, scene.render.background, budget == 1)
        if keep is not None:
            keep.layer_depths = [read_texture(t.depth) for t in used]
            keep.color_weights = [read_texture(t.color_weight) for t in used]
            keep.depth_opacity_ranges = [read_texture(t.depth_opacity_range) for t in used]
            if bounded > 1:
                keep.peel_mask = read_texture(targets.mask)
                keep.peel_mask_tiles = read_texture(targets.mask_tiles)
            keep.image = read_texture(image)
        return image, len(used)

    def _pinhole_front_layer(self, splat_set: SplatSet, view: View) -> LayerTarget:
        """The pinhole front layer of a blurred view's lens-visibility weight, drawn from its
        own draw list (dofsplat.pipeline.pinhole_front_view), which takes the index buffer."""
        front = pinhole_front_view(view)
        draw = draw_list(splat_set, front)
        self._geometry.set_indices(draw.indices)
        self._level0_indices_uploaded = False
        return self.lens_visibility_pass.pinhole_front_layer(self._geometry, front,
                                                             model_spans(draw.ranges))

    @on_own_context
    def render_view(self, scene: Scene, view: View) -> tuple[np.ndarray, int]:
        """One view of ``scene`` (one of ``views``: e.g. a lens sample of "accum") as (H, W, 4)
        float32 linear RGBA, rows top to bottom, and the number of layers it used. The image is
        a flipped view of the read-back, not a copy (an "accum" frame sums many). Unlike
        ``render`` it neither checks the size against the GL limits nor sets ``stats``
        (``render_stats`` gives them)."""
        texture, layers = self._render_view(scene, view)
        return np.flipud(read_texture(texture)), layers

    def _first_target(self, view: View) -> LayerTarget | AlphaTarget:
        """The target of the view rendered last whose sums give its nearest surface's depth (and
        the postfilter's): its first layer, or the alpha pass's depth target, which reads as one
        (``AlphaTarget.depth_opacity_range``)."""
        if view.alpha_compositing:
            return self._alpha_pass.target((view.width, view.height))
        return self._targets[0]

    @on_own_context
    def view_depth(self, scene: Scene, view: View) -> np.ndarray:
        """(H, W) view depth of the nearest surface in one view, rows top to bottom, NaN where
        nothing is: its first layer's mean depth, or in alpha compositing (captures) the
        opacity-weighted mean depth of the splats composited there."""
        _, layers = self._render_view(scene, view)
        shape = (view.height, view.width)
        if not layers:
            return np.full(shape, np.nan)
        sums = read_texture(self._first_target(view).depth_opacity_range)
        depth_sum, weight = sums[..., 0].astype(np.float64), sums[..., 3].astype(np.float64)
        depth = np.divide(depth_sum, weight, out=np.full(shape, np.nan),
                          where=weight > EMPTY_COVERAGE)
        return np.flipud(depth)  # GL rows bottom up

    @on_own_context
    def view_layers(self, scene: Scene, view: View) -> ViewLayers:
        """Every layer of one view read back (for tests and debugging)."""
        keep = ViewLayers()
        self._render_view(scene, view, keep)
        return keep

    @on_own_context
    def setup(self, scene: Scene, view: View) -> ScreenSplats:
        """The setup stage's per-splat outputs of every record, culled or not (the setup pass's
        buffer read back), for tests."""
        splat_set = self._upload(scene)
        self.setup_pass.run(self._geometry, view, model_spans(splat_set.ranges), indexed=False,
                            keep_culled=True)
        return self.setup_pass.read()

    @on_own_context
    def draw_list(self, scene: Scene, view: View) -> DrawList:
        """The records a view draws, as rows of the uploaded splats (those ``setup`` returns)."""
        return draw_list(self._upload(scene), view)

    @on_own_context
    def views(self, scene: Scene, method: str | None = None, samples: int | None = None):
        splat_set = self._upload(scene)
        return method_views(
            scene, splat_set.anchor, method or scene.render.method, samples or scene.render.samples
        )

    # --- a whole image -----------------------------------------------------------------------
    @on_own_context
    def render(self, scene: Scene, *, method: str | None = None, samples: int | None = None,
               repeat: int = 0) -> np.ndarray:
        """The image of ``scene`` as (H, W, 4) float32 linear RGBA, rows top to bottom.

        ``repeat`` >= 1 renders one warm-up frame and ``repeat`` timed frames (each to
        ``ctx.finish()``); ``self.stats['frame_ms']`` is their median. With ``repeat`` 0 one
        frame is rendered and timed (cold: with the first frame's costs). Before any work the
        image size is checked against the GL limits and the machine's memory
        (:func:`dofsplat.gl.limits.check_frame_fits`).
        """
        method = method or scene.render.method
        check_frame_fits(self.ctx, scene, method, self._resident_target_bytes(scene))
        self._make_image_target(scene.camera.width, scene.camera.height)
        views = self.views(scene, method, samples)
        times, image, layers = [], None, 0
        sort_times = []
        for i in range(1 + repeat if repeat else 1):
            self._sort_ms = 0.0
            start = time.perf_counter()
            image, layers = self._render_method(scene, method, views)
            self.ctx.finish()
            if not repeat or i > 0:
                times.append(1e3 * (time.perf_counter() - start))
                sort_times.append(self._sort_ms)
        self.stats = self.render_stats(scene, method, views, statistics.median(times),
                                        layers)
        if views[0].alpha_compositing:  # the CPU depth sorts, part of frame_ms
            self.stats["sort_ms"] = statistics.median(sort_times)
        return image

    def _resident_target_bytes(self, scene: Scene) -> int:
        """Bytes of the layer and image targets made already at the scene's size and precision
        (reused by its next view)."""
        size = (scene.camera.width, scene.camera.height)
        precision = scene.render.accumulation_precision
        targets = self._targets
        same = targets is not None and (targets.size, targets.precision) == (size, precision)
        layers = len(targets.layers) * layer_bytes(precision) + LAYERS_SHARED_BYTES if same else 0
        front = self.lens_visibility_pass.targets
        if front is not None and front.size == size:
            layers += layer_bytes(front.precision) + LAYERS_SHARED_BYTES
        image = RESOLVE_BYTES if self.resolve_pass.has_target(size) else 0
        return size[0] * size[1] * (layers + image)

    def _make_image_target(self, width: int, height: int) -> None:
        """The resolve pass's RGBA32F target, made before any work: an implementation may
        refuse a size its GL limits allow (llvmpipe: 1 GiB a texture, 8192x8192 RGBA32F)."""
        try:
            self.resolve_pass.target((width, height))
        except moderngl.Error as err:
            raise DofsplatError(f"image size {width}x{height}: {self.gl_renderer} cannot make "
                                f"an RGBA32F render target of that size ({err}); make "
                                "camera.width/height (--width/--height) smaller") from None

    def _render_method(self, scene: Scene, method: str, views: list[View]):
        if method == "postfilter":
            tex, layers = self._render_view(scene, views[0])
            if self._postfilter_pass is None:
                self._postfilter_pass = PostfilterPass(self.ctx)
            if layers:  # an empty view is the background, which a blur leaves as it is
                tex = self._postfilter_pass.run(tex, self._first_target(views[0]), views[0],
                                                scene.lens)
            return np.flipud(read_texture(tex)).copy(), layers
        if len(views) == 1:
            image, layers = self.render_view(scene, views[0])
            return image.copy(), layers  # contiguous, not a flipped view of the read-back
        total = np.zeros((views[0].height, views[0].width, 4), np.float64)
        layers = 0
        with progress.bar(len(views), "accum lens samples", unit="view") as bar:
            for view in views:
                image, used = self.render_view(scene, view)
                total += image
                layers = max(layers, used)
                bar.update()
        return (total / len(views)).astype(np.float32), layers

    def _max_coc_px(self, scene: Scene, view: View) -> float:
        """The largest CoC radius (px) of the level-0 surfels in ``view``; a pinhole's is 0
        without a look at them."""
        if scene.lens.aperture_radius == 0.0:
            return 0.0
        return max_coc_radius_px((), view.view_from_local, scene.camera, scene.lens,
                                 self._view_depth_extent(scene, view))

    def _view_depth_extent(self, scene: Scene, view: View) -> tuple[float, float]:
        """The nearest and farthest view depth of the level-0 surfels in ``view`` (of the
        scene uploaded last), reused while the splats, the pose and the image stay."""
        cam = scene.camera
        key = (view.view_from_local.tobytes(), cam.width, cam.height, cam.eta, cam.near, cam.far)
        if self._depth_extent is None or self._depth_extent[0] != key:
            splat_set = self._splat_set
            # Level 0 of each model: the coarser LOD nodes lie among its surfels.
            level0_positions = (splat_set.splats["position"][r.first : r.first + r.level0_count]
                                for r in splat_set.ranges)
            self._depth_extent = key, depth_extent_in_view(level0_positions,
                                                           view.view_from_local, cam)
        return self._depth_extent[1]

    def render_stats(self, scene: Scene, method: str, views: list[View], frame_ms: float,
                     layers: int) -> dict[str, object]:
        """The figures ``render`` leaves in ``stats``, for ``views`` of ``scene`` (by
        ``method``) rendered in ``frame_ms`` with at most ``layers`` layers: for a caller that
        renders the views itself (``render_view``), after the last of them ("splats" counts
        the last view's draw list)."""
        return {
            "frame_ms": frame_ms,
            "splats": len(self._last_draw.indices),
            "splats_per_level": self._last_draw.splats_per_level,
            "surfels": scene.surfel_count,
            "max_coc_px": self._max_coc_px(scene, views[0]),
            "layers": layers,
            "views": len(views),
            "gl_renderer": self.gl_renderer,
            "method": method,
            "width": scene.camera.width,
            "height": scene.camera.height,
        }

    @on_own_context
    def release(self) -> None:
        """Free the uploaded splats, their host copies and the layer targets (the programs
        stay); the next render uploads again."""
        for obj in (self._geometry, self._targets):
            if obj is not None:
                obj.release()
        self.setup_pass.release()
        self.lens_visibility_pass.release()
        if self._alpha_pass is not None:
            self._alpha_pass.release()
        self._geometry = self._targets = None
        self._splat_set = self._last_draw = None
        self._scene_key = None
        self._level0_indices_uploaded = False

