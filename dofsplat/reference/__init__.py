"""The NumPy reference: the same maths as the shaders, stage by stage, for tests on small images.

``splat_setup`` (splat.vert) -> (a blurred opaque view: ``lens_visibility_pass`` over its
``lens_visibility.pinhole_front_layer``) -> ``rasterize`` (splat_quad.vert + the fragment
kernel) -> ``visibility_pass`` / ``accumulation_pass`` per layer -> ``resolve_pass``, or in alpha
compositing ``dofsplat.pipeline.depth_order`` -> ``splat_setup`` -> ``rasterize`` ->
``alpha_composite_pass``; ``render_reference`` runs them exactly as
``dofsplat.gl.renderer.Renderer`` does.
"""

from dofsplat.reference.alpha import alpha_composite_pass
from dofsplat.reference.lens_visibility import lens_visibility_pass
from dofsplat.reference.passes import (
    Fragments,
    accumulation_pass,
    rasterize,
    resolve_pass,
    visibility_pass,
)
from dofsplat.reference.render import ReferenceView, render_reference, render_view
from dofsplat.reference.setup import splat_setup
from dofsplat.screen_splats import Material, ScreenSplats

__all__ = [
    "Fragments",
    "Material",
    "ReferenceView",
    "ScreenSplats",
    "accumulation_pass",
    "alpha_composite_pass",
    "lens_visibility_pass",
    "rasterize",
    "render_reference",
    "render_view",
    "resolve_pass",
    "splat_setup",
    "visibility_pass",
]
