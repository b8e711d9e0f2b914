"""Will a frame fit? The image size against the GL implementation's limits, and the memory its
render targets and read-backs take against what the machine has free, checked before any work
(a 16384x16384 frame otherwise fails after minutes, or takes the machine's memory).

The estimate counts what the renderer allocates per pixel (``dofsplat.gl.passes``: each layer's
R32F bound, (sum rho c, sum rho) target and RGBA32F depth/opacity target, and the peel mask's
and the group bounds' targets the layers share; a blurred view's pinhole front layer; the
RGBA32F resolve target; the postfilter's CoC and image targets) plus the host's read-back of the
image. On llvmpipe all of it is host memory; on a GPU the targets are in its own memory, of which
core GL tells nothing, so there the check is a conservative one.
"""

import os
from pathlib import Path

import moderngl

from dofsplat.errors import DofsplatError
from dofsplat.gl.lens_visibility import FRONT_PRECISION
from dofsplat.gl.passes import COLOR_WEIGHT_DTYPES
from dofsplat.pipeline import layer_budget, uses_lens_visibility
from dofsplat.scene import Scene

#: Bytes per pixel of a layer's targets, less the (sum rho c, sum rho) one: R32F + RGBA32F.
LAYER_FIXED_BYTES = 4 + 16
#: What the layers share (dofsplat.gl.passes.LayerTargets): the R32F farthest near ends, the
#: peel mask's 32-bit depth texture (its tiles, 1/256 of that, not counted) and the RGBA32F
#: bounds of the group accumulated next (counted even where a view never makes it).
LAYERS_SHARED_BYTES = 4 + 4 + 16
#: The resolve pass's RGBA32F image.
RESOLVE_BYTES = 16
#: The postfilter's RG32F CoC and RGBA32F image targets (its tile targets are 1/64 of that).
POSTFILTER_BYTES = 8 + 16
#: The image read back and written by the host: the texture's bytes, the float32 array, the
#: flipped copy and the PNG encoding's temporaries. Measured: 4096x3072, pinhole (2 layers) and
#: blurred (4 layers, before OPAQUE_BLURRED_LAYERS), peak resident memory less that of a 64x48
#: frame: 176 and 240 bytes per pixel, 88 and 80 of them beyond the GL targets.
HOST_BYTES = 80
#: The float64 RGBA sum of the lens-sample views (method accum).
ACCUM_SUM_BYTES = 32
#: Alpha compositing's two RGBA32F targets (colour and opacity; the opacity-weighted depth), in
#: place of the layers (dofsplat.gl.alpha.AlphaTarget).
ALPHA_TARGET_BYTES = 16 + 16
#: ... and under "splat" (a blurred view's depth slabs) the slabs' RGBA32F scratch targets:
#: the pinhole image's colour and depth (two of each, by turns: a slab reads the previous
#: one's at its seam), the pyramid's level 0 (sums and prepared fields, two each), its coarser
#: levels (sums, prepared fields and gathered sums, two each, a quarter the size a level:
#: at most 6 / 3 = 2 targets' worth) and the gathered colour sums (two) and depth sums
#: (dofsplat.gl.alpha.SlabTargets). The guard band (the largest CoC radius on each side) adds
#: to all but the last three; counted at the frame's size here.
ALPHA_SLAB_BYTES = 13 * 16
MEMINFO = Path("/proc/meminfo")


def layer_bytes(precision: str) -> int:
    """Bytes per pixel of one layer's three targets at ``render.accumulation_precision``."""
    return LAYER_FIXED_BYTES + 4 * int(COLOR_WEIGHT_DTYPES[precision][1])


def frame_memory_bytes(width: int, height: int, layers: int, precision: str,
                       method: str, alpha_compositing: bool = False,
                       pinhole_front: bool = False) -> int:
    """Memory a frame of ``width`` x ``height`` with ``layers`` layers takes (estimated); an
    alpha-composited one (captures) peels no layers but holds the alpha pass's targets (and
    under "splat", which may be blurred, its slabs' scratch targets). ``pinhole_front``: also
    the lens-visibility weight's pinhole front layer, a layer's and a peel mask's targets of
    its own (dofsplat.gl.lens_visibility)."""
    views = (ALPHA_TARGET_BYTES if alpha_compositing
             else layers * layer_bytes(precision) + LAYERS_SHARED_BYTES)
    if pinhole_front:
        views += layer_bytes(FRONT_PRECISION) + LAYERS_SHARED_BYTES
    if alpha_compositing and method == "splat":
        views += ALPHA_SLAB_BYTES
    per_pixel = views + RESOLVE_BYTES + HOST_BYTES
    if method == "postfilter":
        per_pixel += POSTFILTER_BYTES
    if method == "accum":
        per_pixel += ACCUM_SUM_BYTES
    return width * height * per_pixel


def blurred_views(scene: Scene, method: str) -> bool:
    """Whether ``method`` renders a view of ``scene`` with CoC blur, before any view is built:
    only method "splat" does (accum's lens views and the postfilter's are pinhole views)."""
    return method == "splat" and scene.lens.aperture_radius > 0.0


def layers_at_most(scene: Scene, method: str) -> int:
    """The most layers a view of ``scene`` peels."""
    return layer_budget(scene, blurred=blurred_views(scene, method))


def available_memory_bytes() -> int | None:
    """The memory the machine can give without swapping (MemAvailable; else the free pages);
    None where neither is known."""
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return None


def size_limit_error(width: int, height: int, limits: dict[str, object]) -> str | None:
    """Why a ``width`` x ``height`` render target exceeds the GL ``limits`` (``ctx.info``:
    GL_MAX_TEXTURE_SIZE, GL_MAX_RENDERBUFFER_SIZE, GL_MAX_VIEWPORT_DIMS), or None."""
    max_viewport = limits["GL_MAX_VIEWPORT_DIMS"]
    for name, max_w, max_h in (
        ("GL_MAX_TEXTURE_SIZE", limits["GL_MAX_TEXTURE_SIZE"], limits["GL_MAX_TEXTURE_SIZE"]),
        ("GL_MAX_RENDERBUFFER_SIZE", limits["GL_MAX_RENDERBUFFER_SIZE"],
         limits["GL_MAX_RENDERBUFFER_SIZE"]),
        ("GL_MAX_VIEWPORT_DIMS", max_viewport[0], max_viewport[1]),
    ):
        if width > max_w or height > max_h:
            return f"exceeds this GL's {name} ({max_w}x{max_h})"
    return None


def memory_error(needed: int, available: int | None) -> str | None:
    """Why a frame needing ``needed`` bytes does not fit in ``available``, or None."""
    if available is None or needed <= available:
        return None
    return (f"needs about {_size(needed)} for its render targets and read-back, more than "
            f"the {_size(available)} this machine has available")


def _size(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.1f} MiB"


def check_frame_fits(ctx: moderngl.Context, scene: Scene, method: str,
                     resident_bytes: int = 0) -> None:
    """A one-line DofsplatError where the scene's image is larger than GL can render or the
    machine can hold. ``resident_bytes``: of the memory the frame needs, what its renderer holds
    already (targets made for an earlier view), which the available memory no longer counts."""
    width, height = scene.camera.width, scene.camera.height
    alpha = scene.compositing() == "alpha"
    layers = 0 if alpha else layers_at_most(scene, method)
    pinhole_front = not alpha and uses_lens_visibility(scene, blurred_views(scene, method))
    needed = frame_memory_bytes(width, height, layers, scene.render.accumulation_precision,
                                method, alpha, pinhole_front) - resident_bytes
    reason = size_limit_error(width, height, ctx.info) or memory_error(
        needed, available_memory_bytes())
    if reason is not None:
        raise DofsplatError(f"image size {width}x{height} {reason}; make camera.width/height "
                            "(--width/--height) smaller")
