"""NumPy twin of the alpha-compositing pass (``[render] compositing = "alpha"``, the captures'
own model; shaders/alpha_composite.frag, ``dofsplat.gl.alpha.AlphaPass``).

Every fragment is composited "over" in the order of its splat, which is the draw order
(``dofsplat.pipeline.depth_order``: nearest centre view depth first), with
α = min(opacity · kernel, ALPHA_MAX): the kernel is the splat's screen kernel with peak 1 when it
is not blurred (3DGS's exp(-dᵀ Σ'⁻¹ d / 2)), and under CoC blur the same kernel widened with its
peak lowered so that its integral is kept (the setup stage's alpha amplitude). The GPU draws the
splats in that order with front-to-back "under" blending of premultiplied colour, which gives
the same sums up to float32.
"""

import numpy as np

from dofsplat.constants import ALPHA_MAX
from dofsplat.reference.passes import Fragments
from dofsplat.screen_splats import ScreenSplats
from dofsplat.view import View


def alpha_composite_pass(frags: Fragments, screen: ScreenSplats, view: View,
                         background: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fragments of the splats composited front to back in their row order (the draw
    order) over ``background``. Returns, in GL orientation, the image (H, W, 4): RGB and
    A = 1 - transmittance, and the depth target (H, W, 4): (Σ T α z, 0, 0, A), z the splat's
    centre view depth (what the postfilter reads)."""
    alpha = np.minimum(frags.weight * screen.opacity[frags.splat], ALPHA_MAX)
    # Per pixel, front to back; rasterize() lists fragments splat by splat, so a stable sort
    # by pixel keeps the draw order within each pixel.
    sequence = np.argsort(frags.pixel, kind="stable")
    pixel, splat, alpha = frags.pixel[sequence], frags.splat[sequence], alpha[sequence]
    # Transmittance in front of each fragment: the product of (1 - alpha) of the fragments before
    # it at its pixel, as a running sum of logs restarted at each pixel (alpha <= ALPHA_MAX < 1).
    log_keep = np.log1p(-alpha)
    running = np.cumsum(log_keep)
    first = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]])
    start = np.repeat(running[first] - log_keep[first], np.diff(np.r_[first, len(pixel)]))
    weight = np.exp(running - log_keep - start) * alpha  # T α
    n = view.width * view.height
    rgb = np.stack([np.bincount(pixel, weight * screen.color[splat, c], minlength=n)
                    for c in range(3)], axis=1)
    coverage = 1.0 - np.exp(np.bincount(pixel, log_keep, minlength=n))
    rgb += (1.0 - coverage)[:, None] * np.asarray(background, np.float64)
    image = np.concatenate([rgb, coverage[:, None]], axis=1)
    depth = np.zeros((n, 4))
    depth[:, 0] = np.bincount(pixel, weight * screen.view_depth[splat], minlength=n)
    depth[:, 3] = coverage
    shape = (view.height, view.width, 4)
    return image.reshape(shape), depth.reshape(shape)
