"""Decisions shared by the GL renderer and the NumPy reference: which views a method renders and
how many surface layers a view needs ("compute only what the scene requires")."""

from dataclasses import dataclass

import numpy as np

from dofsplat.constants import DEFAULT_LAYER_CAP, PINHOLE_LAYERS
from dofsplat.lod import node_levels, select_nodes
from dofsplat.scene import Model, Scene
from dofsplat.splats import SplatSet
from dofsplat.view import View, lens_samples, make_view


def scene_is_opaque(scene: Scene) -> bool:
    return all(
        m.opacity >= 1.0 and m.capture is None
        and (len(m.surfels) == 0 or float(m.surfels.alpha.min()) >= 1.0)
        for m in scene.models
    )


def layer_budget(scene: Scene, blurred: bool) -> int:
    """Surface layers to peel for one view: ``render.layers`` when the user set it; otherwise
    PINHOLE_LAYERS for an opaque view without CoC blur (the front surface, and behind its
    silhouettes' fringes the surface they partly cover) and DEFAULT_LAYER_CAP where the lens
    blurs or something is transparent (``blurred``: the view has CoC blur, ``View.blurred``).
    Peeling stops earlier when a layer comes out empty."""
    if scene.render.layers is not None:
        return scene.render.layers
    return PINHOLE_LAYERS if _opaque_pinhole(scene, blurred) else DEFAULT_LAYER_CAP


def _opaque_pinhole(scene: Scene, blurred: bool) -> bool:
    return not blurred and scene_is_opaque(scene)


def unbounded_last_layer(scene: Scene, blurred: bool) -> bool:
    """Whether the view's last layer takes every fragment behind the ones before it, without a
    visibility pass of its own: the automatic budget of an opaque view without CoC blur. Its
    second layer only shows through the anti-aliasing fringe of the first layer's silhouettes,
    where what lies behind is one surface but for rare stacks of several (their fringe pixels
    then show the coverage-weighted mean of the stack), so a visibility pass to bound it would
    cost a third more for the same image."""
    return scene.render.layers is None and _opaque_pinhole(scene, blurred)


def method_views(scene: Scene, anchor: np.ndarray, method: str, samples: int) -> list[View]:
    """The views a method averages: the centre view with CoC blur for "splat" (and the pinhole
    view under "postfilter"), ``samples`` sheared lens-sample views for "accum"."""
    if method == "accum" and scene.lens.aperture_radius > 0.0:
        offsets = lens_samples(samples) * scene.lens.aperture_radius
        return [make_view(scene, anchor, tuple(o), with_coc=False) for o in offsets]
    return [make_view(scene, anchor, with_coc=method == "splat")]


@dataclass
class DrawRange:
    """One model's share of a draw list: ``count`` indices from ``first``."""

    first: int
    count: int
    model: Model


@dataclass
class DrawList:
    """The splat records a view draws (indices into ``SplatSet.splats``), grouped by model."""

    indices: np.ndarray  # uint32
    ranges: list[DrawRange]
    splats_per_level: list[int]


def draw_list(splat_set: SplatSet, view: View) -> DrawList:
    """Level 0 of every model, or (where the view asks for LOD and the model has a hierarchy)
    the top-down cut chosen by ``dofsplat.lod.select_nodes``."""
    parts, ranges, first = [], [], 0
    per_level = np.zeros(0, np.int64)
    for r in splat_set.ranges:
        h = r.hierarchy
        if h is not None and view.lod_bias is not None:
            local = select_nodes(h, view, splat_set.anchor, view.lod_bias)
            counts = np.bincount(node_levels(h, local), minlength=h.levels)
        else:
            local = np.arange(r.level0_count)
            counts = np.array([r.level0_count])
        parts.append((local + r.first).astype(np.uint32))
        ranges.append(DrawRange(first, len(local), r.model))
        first += len(local)
        size = max(len(per_level), len(counts))
        per_level = np.pad(per_level, (0, size - len(per_level)))
        per_level[: len(counts)] += counts
    indices = np.concatenate(parts) if parts else np.zeros(0, np.uint32)
    return DrawList(indices, ranges, [int(c) for c in per_level])


def depth_order(splat_set: SplatSet, indices: np.ndarray, view: View) -> np.ndarray:
    """The records of a draw list (``indices``) that lie between the view's near and far
    depths, nearest centre view depth first: the order alpha compositing draws them in (the
    GPU's draw list and the NumPy twin's alike). Stable: ties keep their draw-list order."""
    m = view.view_from_local
    position = splat_set.splats["position"][indices].astype(np.float64)
    depth = -(position @ m[2, :3] + m[2, 3])
    keep = (depth >= view.near) & (depth <= view.far)
    return indices[keep][np.argsort(depth[keep], kind="stable")]
