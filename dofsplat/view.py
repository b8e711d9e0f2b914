"""Per-view parameters shared by the GL passes and their NumPy twins.

A ``View`` is one pinhole view of the scene: the camera, or one lens sample of method "accum"
(the eye moved across the lens, the frustum sheared so that the focus plane stays fixed). The
fast DOF method renders the centre view with the CoC blur switched on.

Geometry is uploaded relative to an ``anchor`` (the scene's centre) and the view matrix is built
in float64 for that anchor, so scenes far from the origin keep float32 precision on the GPU.
"""

import math
from dataclasses import dataclass

import numpy as np

from dofsplat.constants import MAX_LIGHTS
from dofsplat.scene import SHADINGS, Scene


@dataclass(frozen=True)
class View:
    width: int
    height: int
    eta: float  # focal length in pixels
    view_from_local: np.ndarray  # (4, 4) float64, column-vector convention
    eye_local: np.ndarray  # (3,) eye position in local coordinates
    lens_shift: np.ndarray  # (2,) lens offset / focus distance (0 for the centre view)
    coc_per_inverse_depth: float  # eta * aperture radius (0: no CoC blur in this view)
    inverse_focus: float
    kappa: float
    disc_kernel: bool  # render.kernel == "disc": the CoC blur is the lens's disc, not a Gaussian
    prefilter_variance: float
    near: float
    far: float
    shading: int  # index into SHADINGS
    ambient: float
    light_vector: np.ndarray  # (L, 4): w = 1 point light position (local), w = 0 direction
    light_color: np.ndarray  # (L, 3) colour * intensity
    lod_bias: float | None = None  # None: draw level 0 (no LOD selection in this view)
    lod_footprint_px: float = 0.0  # LOD also where a node's footprint sigma is this small (px)
    depth_range_scale: float = 1.0  # multiplies each splat's same-surface depth range
    #: render.compositing "alpha": the alpha setup (no culling, shading or lens-shear weight,
    #: peak opacity 1 unblurred) and the sorted alpha-compositing pass instead of the layers
    alpha_compositing: bool = False

    @property
    def depth_scale(self) -> float:
        """Depth buffers hold view depth / depth_scale; float32 keeps its relative precision."""
        return 4.0 * self.far

    @property
    def blurred(self) -> bool:
        return self.coc_per_inverse_depth > 0.0


def make_view(
    scene: Scene,
    anchor: np.ndarray,
    lens_offset: tuple[float, float] = (0.0, 0.0),
    *,
    with_coc: bool | None = None,
) -> View:
    """The view of ``scene`` from the lens point ``lens_offset`` (scene units, camera x and y).

    ``with_coc`` (default: for the lens centre only) switches the per-splat CoC blur on.
    """
    cam, lens = scene.camera, scene.lens
    offset = np.asarray(lens_offset, np.float64)
    if with_coc is None:
        with_coc = not offset.any()
    camera_from_world = cam.view_matrix()
    shift = np.eye(4)
    shift[:2, 3] = -offset
    translate_anchor = np.eye(4)
    translate_anchor[:3, 3] = anchor
    view_from_local = shift @ camera_from_world @ translate_anchor
    eye_world = np.linalg.inv(shift @ camera_from_world)[:3, 3]
    vectors, colors = _lights_local(scene, anchor)
    return View(
        width=cam.width,
        height=cam.height,
        eta=cam.eta,
        view_from_local=view_from_local,
        eye_local=eye_world - anchor,
        lens_shift=offset * lens.inverse_focus,
        coc_per_inverse_depth=cam.eta * lens.aperture_radius if with_coc else 0.0,
        inverse_focus=lens.inverse_focus,
        kappa=lens.kappa,
        disc_kernel=scene.render.kernel == "disc",
        prefilter_variance=scene.render.prefilter_variance,
        near=cam.near,
        far=cam.far,
        shading=SHADINGS.index(scene.render.shading),
        ambient=scene.render.ambient,
        light_vector=vectors,
        light_color=colors,
        # Lens-sample views (the ground truth) and the postfilter's pinhole view use level 0.
        lod_bias=scene.render.lod_bias if scene.render.lod and with_coc else None,
        lod_footprint_px=scene.render.lod_footprint_px,
        depth_range_scale=scene.render.depth_range_scale,
        alpha_compositing=scene.compositing() == "alpha",
    )


def _lights_local(scene: Scene, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vectors = np.zeros((MAX_LIGHTS, 4))
    colors = np.zeros((MAX_LIGHTS, 3))
    for i, light in enumerate(scene.lights[:MAX_LIGHTS]):
        if light.position is not None:
            vectors[i] = (*(np.asarray(light.position) - anchor), 1.0)
        else:
            d = np.asarray(light.direction, np.float64)
            vectors[i] = (*(d / np.linalg.norm(d)), 0.0)
        colors[i] = np.asarray(light.color) * light.intensity
    return vectors, colors


def lens_samples(count: int, seed: int = 0) -> np.ndarray:
    """``count`` stratified points on the unit disc: a Hammersley set (stratified in every
    elementary interval) with a fixed Cranley-Patterson rotation, mapped by Shirley and Chiu's
    concentric map, which keeps the strata's areas."""
    i = np.arange(count)
    u1 = (i + 0.5) / count
    bits = i.astype(np.uint32)
    bits = ((bits & 0x55555555) << 1) | ((bits >> 1) & 0x55555555)
    bits = ((bits & 0x33333333) << 2) | ((bits >> 2) & 0x33333333)
    bits = ((bits & 0x0F0F0F0F) << 4) | ((bits >> 4) & 0x0F0F0F0F)
    bits = ((bits & 0x00FF00FF) << 8) | ((bits >> 8) & 0x00FF00FF)
    bits = (bits << 16) | (bits >> 16)
    u2 = bits.astype(np.float64) / 2.0**32
    rotation = np.random.default_rng(seed).random(2)
    return concentric_disc((u1 + rotation[0]) % 1.0, (u2 + rotation[1]) % 1.0)


def concentric_disc(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Shirley-Chiu concentric map of the unit square onto the unit disc."""
    a, b = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
    first = np.abs(a) > np.abs(b)
    safe_a = np.where(a == 0.0, 1.0, a)
    safe_b = np.where(b == 0.0, 1.0, b)
    r = np.where(first, a, b)
    phi = np.where(first, (math.pi / 4) * (b / safe_a), math.pi / 2 - (math.pi / 4) * (a / safe_b))
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
