"""Level of detail driven by the blur (DESIGN §3 "LOD").

``build_hierarchy`` merges a model's surfels into coarser levels offline: level l groups the
surfels by a grid cell of 2^l times the median surfel radius and by their dominant normal
direction (one of six, so opposite sides of a thin object never merge). Each node is moment
matched to its children: area-weighted mean position, normal, colour and opacity; area = sum of
the children's; covariance = that of the children's Gaussians, projected into the node's tangent
plane (elliptical axes). Relative to level 0 a node carries an isotropic "LOD blur" variance
(its largest tangent variance minus its children's level-0 variance).

``select_nodes`` picks per view, top down, the coarsest node whose projected LOD blur fits in
``lod_bias`` times the view's blur (the DOF variance plus the prefilter), less where the node
blurs an edge between colours (``_color_allowance``), or whose footprint is at most
``lod_footprint_px`` (a sharp view of a scan denser than its pixels), so that every
level-0 surfel is covered exactly once; the kernel then adds only the rest of the DOF variance
(``splat.vert``). Hierarchies are cached on disk, keyed by the content of the surfels and by
the builder: its parameters, the code of the modules that build it (``BUILDER_MODULES``) and
the package version, so an edit of the builder never reads an old entry.
"""

import functools
import hashlib
import importlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dofsplat import cache, progress
from dofsplat.constants import (
    KERNEL_CUTOFF_SIGMA,
    LOD_COLOR_TOLERANCE,
    LOD_NODE_OVERLAP,
    SIGMA_PER_RADIUS,
)
from dofsplat.surfels import Surfels, tangent_frame
from dofsplat.version import VERSION
from dofsplat.view import View

#: Coarsening stops when a level has at most this many nodes ...
ROOT_NODES = 64
#: ... or when a level keeps more than this fraction of the previous one (nothing left to merge).
MIN_REDUCTION = 0.9
MAX_LEVELS = 16
#: The (i, j) entries, i <= j, that determine a symmetric 3 x 3 matrix.
SYMMETRIC_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
#: The modules whose code builds a hierarchy (this one, the surfels' tangent frames, the
#: constants): their source is part of every cache key.
BUILDER_MODULES = ("dofsplat.lod", "dofsplat.surfels", "dofsplat.surfels.area",
                   "dofsplat.constants")


@dataclass
class Hierarchy:
    """All levels of one model, level 0 (the surfels themselves) first, as flat node arrays."""

    position: np.ndarray  # (M, 3) float64, world
    axis_u: np.ndarray  # (M, 3) tangent axes scaled by the sigmas
    axis_v: np.ndarray  # (M, 3)
    color: np.ndarray  # (M, 3)
    alpha: np.ndarray  # (M,)
    area: np.ndarray  # (M,)
    lod_variance: np.ndarray  # (M,) isotropic LOD blur, scene units^2 (0 at level 0)
    #: (M,) plane deviation, scene units: a surfel's (surfels.area.plane_deviation); a node's
    #: bounds its children's, max over them of delta_child + |n_node . (c_child - c_node)|
    deviation: np.ndarray
    #: (M,) colour contrast between a node's children (``_node_color_deviation``; 0 at level
    #: 0): ``select_nodes`` shrinks the LOD blur it allows where a node would blur an edge
    #: between colours
    color_deviation: np.ndarray
    parent: np.ndarray  # (M,) index of the parent node, -1 at the top level
    level_offsets: np.ndarray  # (L + 1,) nodes of level l are [offsets[l], offsets[l + 1])

    @property
    def levels(self) -> int:
        return len(self.level_offsets) - 1

    def __len__(self) -> int:
        return len(self.area)

    @functools.cached_property
    def long_axis_variance(self) -> np.ndarray:
        """(M,) each node's larger tangent-axis variance (scene units^2), for the footprint rule
        of ``select_nodes``: view-independent, so computed once per hierarchy, not per frame
        (60 ms a frame at 1.4M nodes)."""
        return np.maximum(np.einsum("ij,ij->i", self.axis_u, self.axis_u),
                          np.einsum("ij,ij->i", self.axis_v, self.axis_v))

    @functools.cached_property
    def contrasted_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """The nodes whose colour contrast exceeds LOD_COLOR_TOLERANCE (the only ones
        ``_color_allowance`` can give less than 1) and their unit normals (u x v), once per
        hierarchy: a frame then needs only their facing."""
        node = np.flatnonzero(self.color_deviation > LOD_COLOR_TOLERANCE)
        normal = np.cross(self.axis_u[node], self.axis_v[node])
        return node, normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)

    @functools.cached_property
    def subtree_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(M,) per node, for the cull of ``select_nodes``: the largest distance from its
        centre of a node centre below it (scene units), and the largest long-axis sigma of it
        and the nodes below it. Built bottom up (a parent's bounds contain its children's),
        once per hierarchy."""
        radius = np.zeros(len(self))
        sigma = np.sqrt(self.long_axis_variance)
        for level in range(self.levels - 1):
            lo, hi = self.level_offsets[level], self.level_offsets[level + 1]
            parent = self.parent[lo:hi]
            reach = np.linalg.norm(self.position[lo:hi] - self.position[parent], axis=1)
            np.maximum.at(radius, parent, reach + radius[lo:hi])
            np.maximum.at(sigma, parent, sigma[lo:hi])
        return radius, sigma


def _direction_class(normal: np.ndarray) -> np.ndarray:
    """0..5: the dominant axis of the normal and its sign."""
    axis = np.argmax(np.abs(normal), axis=1)
    sign = normal[np.arange(len(normal)), axis] > 0
    return (2 * axis + sign).astype(np.int64)


def _cell_keys(cell: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """One int64 per (cell, direction): 20 bits per cell coordinate and 3 for the direction
    where the grid is small enough (fast 1-D unique), else the rank of the row."""
    if len(cell) and cell.max() < (1 << 20):
        return (cell[:, 0] << 43) | (cell[:, 1] << 23) | (cell[:, 2] << 3) | direction
    rows = np.column_stack([cell, direction])
    return np.unique(rows, axis=0, return_inverse=True)[1].ravel().astype(np.int64)


def _tangent_ellipse(normal: np.ndarray, cov: np.ndarray, floor: np.ndarray):
    """The tangent-plane axes (scaled by the standard deviations) of 3x3 covariances projected
    into the planes of the given normals, with both variances at least ``floor``."""
    t1, t2 = tangent_frame(normal)
    frame = np.stack([t1, t2], axis=2)  # (M, 3, 2)
    c2 = np.einsum("mia,mij,mjb->mab", frame, cov, frame)
    a, b, d = c2[:, 0, 0], c2[:, 0, 1], c2[:, 1, 1]
    half_trace, root = 0.5 * (a + d), np.sqrt(0.25 * (a - d) ** 2 + b**2)
    lam1, lam2 = half_trace + root, half_trace - root
    theta = 0.5 * np.arctan2(2 * b, a - d)
    e1 = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    e2 = np.stack([-np.sin(theta), np.cos(theta)], axis=1)  # det [e1 e2] = +1: keeps u x v ~ n
    lam1 = np.maximum(lam1, floor)
    lam2 = np.maximum(lam2, floor)
    axis_u = np.einsum("mia,ma->mi", frame, e1) * np.sqrt(lam1)[:, None]
    axis_v = np.einsum("mia,ma->mi", frame, e2) * np.sqrt(lam2)[:, None]
    return axis_u, axis_v, lam1


def build_hierarchy(surfels: Surfels) -> Hierarchy:
    """Coarser levels by spatial merging until a small root set (vectorised per level)."""
    n = len(surfels)
    position = np.asarray(surfels.position, np.float64)
    normal = surfels.normal.astype(np.float64)
    area = (surfels.area if surfels.area is not None else np.ones(n)).astype(np.float64)
    sigma2 = (SIGMA_PER_RADIUS * surfels.radius.astype(np.float64)) ** 2
    t1, t2 = tangent_frame(normal) if n else (np.zeros((0, 3)), np.zeros((0, 3)))
    sigma = np.sqrt(sigma2)[:, None]
    t1 *= sigma
    t2 *= sigma

    levels = [dict(position=position, axis_u=t1, axis_v=t2,
                   color=surfels.color.astype(np.float64), alpha=surfels.alpha.astype(np.float64),
                   area=area, lod_variance=np.zeros(n),
                   deviation=surfels.plane_deviation.astype(np.float64),
                   color_deviation=np.zeros(n))]
    parents: list[np.ndarray] = []
    if n > ROOT_NODES:
        centre = 0.5 * (position.min(axis=0) + position.max(axis=0))
        rel = position - centre
        positive = surfels.radius[surfels.radius > 0]
        h0 = float(np.median(positive)) if len(positive) else 1.0
        cell = np.floor((rel - rel.min(axis=0)) / h0).astype(np.int64)
        direction = _direction_class(normal)
        # Moments of the current level's nodes (they add exactly when nodes merge). The second
        # moment A (cov + p p^T) is symmetric: its SYMMETRIC_PAIRS entries, column by column,
        # with no N x 3 x 3 temporaries (with the field-by-field join below, 10^7 surfels
        # build at a 3.2 GB peak instead of 5.4 GB, in 21 s instead of 31 s).
        app = np.empty((n, len(SYMMETRIC_PAIRS)))
        for col, (i, j) in enumerate(SYMMETRIC_PAIRS):
            app[:, col] = area * (sigma2 * ((i == j) - normal[:, i] * normal[:, j])
                                  + rel[:, i] * rel[:, j])
        m = dict(a=area, ap=area[:, None] * rel, app=app,
                 an=area[:, None] * normal, ac=area[:, None] * levels[0]["color"],
                 aalpha=area * levels[0]["alpha"], asigma2=area * sigma2)
        del app, rel, normal, sigma2
        count = n
        with progress.bar(None, f"LOD levels of {n} surfels", unit="level") as built:
            for _ in range(MAX_LEVELS):
                cell = cell >> 1
                # first: one member of each new node, whose (coarser) cell and direction it
                # keeps.
                keys, first, parent = np.unique(_cell_keys(cell, direction), return_index=True,
                                                return_inverse=True)
                groups = len(keys)
                if groups > MIN_REDUCTION * count:
                    break
                parents.append(parent)
                m = {k: _group_sum(v, parent, groups) for k, v in m.items()}
                cell, direction = cell[first], direction[first]
                node = _node_level(m, centre)
                node["deviation"] = _node_deviation(levels[-1], node, parent, groups)
                node["color_deviation"] = _node_color_deviation(levels[-1], node, parent, groups)
                levels.append(node)
                built.update()
                count = groups
                if groups <= ROOT_NODES:
                    break

    offsets = np.cumsum([0] + [len(lv["area"]) for lv in levels])
    parent_all = np.full(offsets[-1], -1, np.int64)
    for lv, p in enumerate(parents):
        parent_all[offsets[lv]:offsets[lv + 1]] = p + offsets[lv + 1]
    cat = {}
    for key in list(levels[0]):  # field by field, each level's copy freed as it is joined
        cat[key] = np.concatenate([lv.pop(key) for lv in levels])
    return Hierarchy(**cat, parent=parent_all, level_offsets=offsets)


def _group_sum(values: np.ndarray, group: np.ndarray, groups: int) -> np.ndarray:
    flat = values.reshape(len(values), -1)
    out = np.stack([np.bincount(group, flat[:, j], groups) for j in range(flat.shape[1])], 1)
    return out.reshape((groups, *values.shape[1:]))


def _node_level(m: dict, centre: np.ndarray) -> dict:
    a = m["a"]
    safe = np.where(a > 0, a, 1.0)
    mean = m["ap"] / safe[:, None]
    cov = np.empty((len(a), 3, 3))
    for col, (i, j) in enumerate(SYMMETRIC_PAIRS):
        cov[:, i, j] = cov[:, j, i] = m["app"][:, col] / safe - mean[:, i] * mean[:, j]
    normal = m["an"] / np.maximum(np.linalg.norm(m["an"], axis=1, keepdims=True), 1e-300)
    child_sigma2 = m["asigma2"] / safe
    axis_u, axis_v, lam1 = _tangent_ellipse(normal, cov, child_sigma2)
    return dict(position=mean + centre, axis_u=axis_u, axis_v=axis_v,
                color=m["ac"] / safe[:, None], alpha=m["aalpha"] / safe, area=a,
                lod_variance=np.maximum(lam1 - child_sigma2, 0.0))


def _node_deviation(children: dict, node: dict, parent: np.ndarray, groups: int) -> np.ndarray:
    """(groups,) a node's plane deviation: the largest, over its children, of the child's own
    plus its centre's distance off the node's tangent plane (so it bounds the level-0
    surfels' distances below it, up to their own deviations)."""
    normal = np.cross(node["axis_u"], node["axis_v"])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    off = np.abs(np.einsum("ij,ij->i", children["position"] - node["position"][parent],
                           normal[parent]))
    out = np.zeros(groups)
    np.maximum.at(out, parent, children["deviation"] + off)
    return out


def _node_color_deviation(children: dict, node: dict, parent: np.ndarray,
                          groups: int) -> np.ndarray:
    """(groups,) a node's colour contrast between its children: the RMS over channels of the
    area-weighted standard deviation of their mean colours about the node's. A texture finer
    than the children is averaged in each of them (the blur the node adds changes little),
    while an edge between colours sets them apart."""
    offset = children["color"] - node["color"][parent]
    weighted = children["area"] * np.einsum("ij,ij->i", offset, offset)
    area = node["area"]
    variance = np.bincount(parent, weighted, groups) / np.where(area > 0, area, 1.0)
    return np.sqrt(variance / 3.0)


# --- per-frame selection ---------------------------------------------------------------------
def select_nodes(h: Hierarchy, view: View, anchor: np.ndarray, lod_bias: float, *,
                 cull: bool = True) -> np.ndarray:
    """Indices (into the hierarchy) of the top-down cut: per node, it is acceptable when its
    projected LOD blur (eta/z)^2 * lod_variance is at most lod_bias * (sigma_dof^2 +
    prefilter) times its colour allowance (``_color_allowance``), or its projected footprint
    (eta/z) * (long axis sigma) at most ``view.lod_footprint_px``; a node is selected when
    acceptable and no ancestor is. Level 0 is always acceptable, so every surfel is covered by
    exactly one selected node.

    ``cull``: less the nodes whose subtree cannot reach the image. A node of level
    CULL_TEST_LEVEL or above whose bound lies outside the view (``_outside_view``) counts as
    acceptable, so that it covers its subtree, and is not selected; a finer node is judged by
    its ancestor on that level, whose bound holds its own (conservative, and the test costs a
    pass over the coarse levels only: on every selected node it cost 0.07 s a frame on the
    floor of the 10^7-surfel layout). Every stage after the cut would cull those nodes too,
    so the image is unchanged and the setup pass sets up only what can be seen."""
    m = view.view_from_local
    first_coarse = h.level_offsets[1]  # level 0 is acceptable by definition: skip it
    coarse = slice(first_coarse, None)
    z = -(h.position[coarse] @ m[2, :3] + (m[2, 3] - anchor @ m[2, :3]))
    z_safe = np.maximum(z, view.near)
    coc = view.coc_per_inverse_depth * np.abs(1.0 / z_safe - view.inverse_focus)
    allowed = (lod_bias * ((view.kappa * coc) ** 2 + view.prefilter_variance)
               * _color_allowance(h, view, anchor, first_coarse))
    acceptable = np.ones(len(h), bool)
    px2_per_unit2 = (view.eta / z_safe) ** 2
    # The disc kernel widens a blurred coarse node (CoC > 0, as splat.vert's
    # node_overlap_variance) to LOD_NODE_OVERLAP times its LOD variance.
    blur_per_lod = np.where((coc > 0) & view.disc_kernel, LOD_NODE_OVERLAP, 1.0)
    acceptable[coarse] = ((px2_per_unit2 * blur_per_lod * h.lod_variance[coarse] <= allowed)
                          | (px2_per_unit2 * h.long_axis_variance[coarse]
                             <= view.lod_footprint_px ** 2)) & (
        z > view.near
    )
    outside = np.zeros(len(h), bool)
    if cull:
        first = h.level_offsets[min(CULL_TEST_LEVEL, h.levels - 1)]
        outside[first:] = _outside_view(h, view, anchor, first)
        acceptable |= outside
    covered = np.zeros(len(h), bool)  # this node or an ancestor is acceptable
    selected = np.zeros(len(h), bool)
    for level in range(h.levels - 1, 0, -1):
        lo, hi = h.level_offsets[level], h.level_offsets[level + 1]
        parent = h.parent[lo:hi]
        above = covered[parent] if level < h.levels - 1 else np.zeros(hi - lo, bool)
        selected[lo:hi] = acceptable[lo:hi] & ~above
        covered[lo:hi] = above | acceptable[lo:hi]
    n0 = h.level_offsets[1]  # level 0: every surfel without a selected ancestor
    selected[:n0] = ~covered[h.parent[:n0]] if h.levels > 1 else True
    return np.flatnonzero(selected & ~outside)


def _color_allowance(h: Hierarchy, view: View, anchor: np.ndarray, first: int) -> np.ndarray:
    """(M - first,) the factor, at most 1, on the LOD blur each node from ``first`` on may add:
    the colour error a node's extra blur brings grows with the contrast it blurs, so beyond
    LOD_COLOR_TOLERANCE the allowance shrinks in proportion to it. The contrast counts times
    the cosine of the viewing angle: a receding surface's texture is compressed on screen
    along its slope, where the blur averages more of it and the extra blur changes less."""
    allowance = np.ones(len(h) - first)
    node, normal = h.contrasted_nodes  # all coarse: level 0's contrast is 0
    to_node = h.position[node] - (anchor + view.eye_local)
    facing = np.abs(np.einsum("ij,ij->i", normal, to_node)) / np.maximum(
        np.sqrt(np.einsum("ij,ij->i", to_node, to_node)), 1e-300)
    allowance[node - first] = LOD_COLOR_TOLERANCE / np.maximum(h.color_deviation[node] * facing,
                                                               LOD_COLOR_TOLERANCE)
    return allowance


#: ``select_nodes`` culls a node whose subtree lies outside the image by more than this factor
#: times the largest screen bound any node of it can have, plus CULL_MARGIN_PX: the setup stage
#: would cull each of them anyway (its bound is at most DISC_BOUND_PER_COC R + 3 sigma for the
#: disc, 3 kappa R + 3 sigma for the Gaussian), so the image is the same and the setup pass
#: sets up only what can be seen (the 10^7-surfel default layout's floor, which reaches below
#: and beside the image: 2.7M of its nodes were drawn for 0.84M in view). The factor also holds
#: the disc kernel's widening of coarse nodes (LOD_NODE_OVERLAP: sigma up to sqrt(1.45) = 1.2
#: times the node's own): it must stay at least sqrt(LOD_NODE_OVERLAP).
CULL_BOUND_FACTOR = 1.25
CULL_MARGIN_PX = 2.0
#: Nodes finer than this level are judged by their ancestor on it (see ``select_nodes``).
CULL_TEST_LEVEL = 2
#: The disc kernel's bound along a footprint's long axis is R + 3 sigma when the footprint is
#: round and tends to sqrt(2) R when it is a thin line (kernel_shape's b and shrink).
DISC_BOUND_PER_COC = 1.5


def _outside_view(h: Hierarchy, view: View, anchor: np.ndarray, first: int) -> np.ndarray:
    """(M - first,) whether each node from ``first`` on cannot reach the image: its bounding
    sphere (``Hierarchy.subtree_bounds``, widened by CULL_BOUND_FACTOR * KERNEL_CUTOFF_SIGMA of
    its largest sigma) lies wholly beyond the near or far plane, or wholly outside one of the
    four image edges moved out by the largest CoC bound over the sphere's depths and the
    prefilter's (times CULL_BOUND_FACTOR, plus CULL_MARGIN_PX)."""
    radius, sigma = h.subtree_bounds
    sphere = radius[first:] + CULL_BOUND_FACTOR * KERNEL_CUTOFF_SIGMA * sigma[first:]
    m = view.view_from_local
    position = h.position[first:]
    x, y, z = (position @ m[row, :3] + (m[row, 3] - anchor @ m[row, :3]) for row in range(3))
    z = -z
    outside = (z + sphere < view.near) | (z - sphere > view.far)
    # The largest CoC over the sphere's depths is at one of its ends (it grows monotonically
    # away from the focus plane on either side).
    coc = view.coc_per_inverse_depth * np.maximum(
        np.abs(1.0 / np.maximum(z - sphere, view.near) - view.inverse_focus),
        np.abs(1.0 / np.maximum(z + sphere, view.near) - view.inverse_focus))
    coc_bound = DISC_BOUND_PER_COC if view.disc_kernel else KERNEL_CUTOFF_SIGMA * view.kappa
    margin_px = CULL_BOUND_FACTOR * (coc_bound * coc + KERNEL_CUTOFF_SIGMA
                                     * np.sqrt(view.prefilter_variance)) + CULL_MARGIN_PX
    for eye, half, shift in ((x, 0.5 * view.width, view.lens_shift[0]),
                             (y, 0.5 * view.height, view.lens_shift[1])):
        for side in (1.0, -1.0):
            # Outside this edge: side * (x / z + shift) > (half + margin) / eta everywhere in
            # the sphere, i.e. it lies beyond the plane side * x - t z = 0 by more than its
            # radius.
            t = (half + margin_px) / view.eta - side * shift
            outside |= (side * eye - t * z) > sphere * np.sqrt(1.0 + t * t)
    return outside


def node_levels(h: Hierarchy, index: np.ndarray) -> np.ndarray:
    """The level of each node index."""
    return np.searchsorted(h.level_offsets, index, side="right") - 1


# --- cache -----------------------------------------------------------------------------------
def build_parameters() -> dict[str, float]:
    """The parameters ``build_hierarchy`` reads (as they are now: part of the cache key)."""
    return {"root_nodes": ROOT_NODES, "min_reduction": MIN_REDUCTION, "max_levels": MAX_LEVELS,
            "sigma_per_radius": SIGMA_PER_RADIUS}


@functools.cache
def builder_digest(modules: tuple[str, ...] = BUILDER_MODULES) -> str:
    """A hash of the builder's code (the files of ``modules``) and the package version: read
    once per process."""
    digest = hashlib.blake2b(VERSION.encode(), digest_size=16)
    for name in modules:
        digest.update(Path(importlib.import_module(name).__file__).read_bytes())
    return digest.hexdigest()


def content_key(surfels: Surfels) -> str:
    """The cache key of the hierarchy of ``surfels``: their arrays, the build parameters and
    the builder's code."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(f"lod-{builder_digest()}-{sorted(build_parameters().items())}".encode())
    for array in (surfels.position, surfels.normal, surfels.radius, surfels.color, surfels.alpha,
                  surfels.area if surfels.area is not None else np.zeros(0)):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def cache_path(surfels: Surfels) -> Path:
    """The cache entry of the hierarchy of ``surfels``."""
    return cache.entries_dir() / f"{content_key(surfels)}{cache.ENTRY_SUFFIX}"


def load_or_build(surfels: Surfels, use_cache: bool = True) -> Hierarchy:
    """The hierarchy of ``surfels`` from the cache (:mod:`dofsplat.cache`: bounded, least
    recently used entries evicted), or built and cached."""
    path = cache_path(surfels)
    limit = cache.max_bytes() if use_cache else 0  # a bad limit fails before the build
    if use_cache and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as data:
                h = Hierarchy(**{k: data[k] for k in Hierarchy.__dataclass_fields__})
            cache.touch(path)
            return h
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is rebuilt below
    h = build_hierarchy(surfels)
    if use_cache:
        cache.write_entry(path, lambda f: np.savez(
            f, **{k: getattr(h, k) for k in Hierarchy.__dataclass_fields__}), limit)
    return h
