"""The pinhole front layer that a blurred opaque view's lens-visibility weight samples
(dofsplat.pipeline.uses_lens_visibility; the weight itself: shaders/lens_visibility.glsl, in the
view's accumulation passes). NumPy twin: dofsplat.reference.lens_visibility.pinhole_front_layer."""

import moderngl

from dofsplat.gl.geometry import SplatGeometry
from dofsplat.gl.passes import (
    LayerPasses,
    LayerTarget,
    LayerTargets,
    SetupPass,
    SetupSpan,
    view_uniforms,
)
from dofsplat.view import View

#: The storage of the front layer's sums (a key of dofsplat.gl.passes.COLOR_WEIGHT_DTYPES).
FRONT_PRECISION = "float32"


class LensVisibilityPass:
    """The pinhole front view's draw list set up (a setup pass of its own, so the blurred
    view's rows stay), its first layer bounded and accumulated into targets of its own: the
    layers' passes, as a pinhole view draws its first layer."""

    def __init__(self, ctx: moderngl.Context, layer_passes: LayerPasses) -> None:
        self.ctx = ctx
        self.layer_passes = layer_passes
        self.setup_pass = SetupPass(ctx)
        self.targets: LayerTargets | None = None

    def pinhole_front_layer(self, geometry: SplatGeometry, pinhole: View,
                            spans: list[SetupSpan]) -> LayerTarget:
        """The first layer of ``pinhole`` (dofsplat.pipeline.pinhole_front_view; its draw list
        in ``geometry``'s indices), its sums read as the twin's ``pinhole_front_layer``. Its
        coverage is float32 whatever ``render.accumulation_precision``: float16 would move the
        weights, and with them the float32 depth sums of every layer."""
        size = (pinhole.width, pinhole.height)
        if self.targets is None or self.targets.size != size:
            self.release_targets()
            self.targets = LayerTargets(self.ctx, size, FRONT_PRECISION)
        self.setup_pass.run(geometry, pinhole, spans)
        values = view_uniforms(pinhole)
        self.layer_passes.visibility(self.targets, 0, self.setup_pass, values,
                                     bound_by_discs_only=False, followed=False)
        self.layer_passes.accumulation(self.targets, 0, 1, self.setup_pass, values,
                                       bounding_only=True)
        return self.targets[0]

    def release_targets(self) -> None:
        if self.targets is not None:
            self.targets.release()
            self.targets = None

    def release(self) -> None:
        """Free the targets and the setup buffers (the programs stay)."""
        self.release_targets()
        self.setup_pass.release()
