"""NumPy twin of the peel mask (dofsplat.gl.passes.LayerPasses.visibility): the farthest near
end a visibility pass records beside its bound (shaders/visibility.frag's second target), the
mask pass after it (shaders/peel_mask.frag), whose values (dofsplat.constants MASK_*) say per
pixel whether later visibility passes have work there, and the mask's tiles
(shaders/peel_tiles.frag). The reference itself peels every pixel: the mask only spares the GPU
work whose result is known, so images are the same with it.

Buffers in GL window orientation (row 0 at the bottom), as the GPU textures read back.
"""

import numpy as np

from dofsplat.constants import EMPTY_DEPTH, MASK_OPEN, MASK_TILE_PX, mask_finished_depth
from dofsplat.reference.passes import Fragments
from dofsplat.view import View


def farthest_near_end(frags: Fragments, view: View, previous_layer_depth: np.ndarray | None,
                      bound_by_discs_only: bool = False) -> np.ndarray:
    """(H, W): per pixel the farthest near end (depth - range, / depth_scale) of the fragments
    that bound the layer and are not taken by earlier layers (those visibility_pass takes);
    -EMPTY_DEPTH (nearer than any bound) where there is none, as the GPU's clear reads."""
    near = (frags.view_depth - frags.depth_range) / view.depth_scale
    keep = frags.inside_disc if bound_by_discs_only else frags.bounds_layer
    if previous_layer_depth is not None:
        keep = keep & (near > previous_layer_depth.ravel()[frags.pixel])
    out = np.full(view.width * view.height, -EMPTY_DEPTH)
    np.maximum.at(out, frags.pixel[keep], near[keep])
    return out.reshape(view.height, view.width)


def peel_mask(layer: int, layer_depth: np.ndarray, farthest: np.ndarray,
              mask: np.ndarray | None) -> np.ndarray:
    """The mask after layer ``layer``'s visibility pass, from its bound, its
    ``farthest_near_end`` and the mask before it (None for the first layer: the clear,
    mask_finished_depth(0)). Where the layer is empty the mask stays; elsewhere
    mask_finished_depth(layer) where no fragment that bounds the layer lies beyond its bound,
    else MASK_OPEN, written after the first layer only where the mask is open (depth test
    LEQUAL: finished pixels stay finished)."""
    covered = layer_depth < EMPTY_DEPTH
    value = np.where(farthest > layer_depth, MASK_OPEN, mask_finished_depth(layer))
    if mask is None:
        mask = np.full(layer_depth.shape, mask_finished_depth(0))
        write = covered
    else:
        write = covered & (value <= mask)
    return np.where(write, value, mask)


def mask_tiles(mask: np.ndarray) -> np.ndarray:
    """The greatest mask value over each MASK_TILE_PX square (the last row and column of tiles
    over what is left of the image)."""
    h, w = mask.shape
    rows, cols = -(-h // MASK_TILE_PX), -(-w // MASK_TILE_PX)
    padded = np.zeros((rows * MASK_TILE_PX, cols * MASK_TILE_PX))
    padded[:h, :w] = mask
    return padded.reshape(rows, MASK_TILE_PX, cols, MASK_TILE_PX).max(axis=(1, 3))
