"""Area weights that make the surfels' object-space kernels a partition of unity (DESIGN §3).

Each surfel j carries a truncated, renormalised tangent-plane Gaussian Ĝ_j (sigma_j =
SIGMA_PER_RADIUS * radius_j, cut at KERNEL_CUTOFF_SIGMA sigmas, divided by the mass inside the
cut so it still integrates to 1). With area weights A_j chosen so that Σ_j A_j Ĝ_j ≈ 1 on the
surface, the screen-space sum Σ rho is the pixel's coverage whatever the view, blur or LOD level.

The weights are found at load time by a damped fixed-point iteration on the kernel sums at the
surfel centres, over a neighbour list built once: O(N k) per iteration.
"""

import numpy as np
from scipy.spatial import cKDTree

from dofsplat.constants import KERNEL_CUTOFF_SIGMA, KERNEL_TRUNCATED_MASS, SIGMA_PER_RADIUS
from dofsplat.surfels.estimate import knn

#: Neighbours j count towards S_k only when n_j . n_k exceeds this: the other side of a thin
#: sheet, or a fold, must not dilute the weights of this side.
SAME_SIDE_COS = 0.5
#: Damping exponent of the iteration A <- A * S^-DAMPING: 1 overshoots and oscillates on
#: jittered samples, 0.7 converges in a few steps (DESIGN §3).
DAMPING = 0.7
#: Neighbours (itself included) over which the centre sums run. They must cover the kernel's
#: support, pi (KERNEL_CUTOFF_SIGMA * SIGMA_PER_RADIUS * radius)^2 / spacing^2 ~ 14 samples at
#: radius = spacing. Radii much larger than the spacing need more (at 1.25 spacing, 16 left
#: the mean coverage at 1.03 on a jittered plane, 24 at 0.998).
AREA_NEIGHBOURS = 16
#: Pairs per batch when evaluating kernels: bounds the temporaries whatever N is.
_BATCH = 1 << 21


def _pair_kernel(d: np.ndarray, normal_j: np.ndarray, radius_j: np.ndarray) -> np.ndarray:
    """Ĝ_j(p_j + d) for pairs: d (M, 3) offsets from surfel j's centre, its normal and radius.

    The offset is projected onto j's tangent plane; points further than radius_j off that plane
    get 0 so that two sheets close in space do not add up. A zero radius is a zero-width kernel
    and contributes nothing (rather than a division by zero).
    """
    normal_j = np.asarray(normal_j, np.float64)
    along = np.einsum("ij,ij->i", d, normal_j)
    tangent_sq = np.maximum(np.einsum("ij,ij->i", d, d) - along**2, 0.0)
    sigma = SIGMA_PER_RADIUS * np.asarray(radius_j, np.float64)
    var = sigma**2
    ok = (var > 0) & (np.abs(along) <= radius_j) & (tangent_sq <= (KERNEL_CUTOFF_SIGMA**2) * var)
    safe_var = np.where(ok, var, 1.0)
    norm = 2.0 * np.pi * safe_var * KERNEL_TRUNCATED_MASS
    value = np.exp(-tangent_sq / (2.0 * safe_var)) / norm
    return np.where(ok, value, 0.0)


def _neighbour_lists(position: np.ndarray, k: int, neighbours: np.ndarray | None) -> np.ndarray:
    """(N, k) nearest neighbours, itself included: the first k columns of ``neighbours`` when
    the caller already has them (one k-NN query shared with the estimators), else a query."""
    n = len(position)
    k = max(1, min(k, n))
    if neighbours is not None and neighbours.shape[1] >= k:
        idx = neighbours[:, :k]
    else:
        _, idx = knn(position, k)
    return idx.astype(np.int64 if n > np.iinfo(np.int32).max else np.int32)


def _centre_kernel_matrix(
    position: np.ndarray, normal: np.ndarray, radius: np.ndarray, idx: np.ndarray
) -> np.ndarray:
    """W (N, k) with W[i, m] = Ĝ_j(p_i) for j = idx[i, m] when j is on i's side
    (n_j . n_i > SAME_SIDE_COS), else 0. Then S = (W * A[idx]).sum(1)."""
    n, k = idx.shape
    w = np.empty((n, k), np.float32)
    rows_per_batch = max(1, _BATCH // k)
    for start in range(0, n, rows_per_batch):
        stop = min(n, start + rows_per_batch)
        j = idx[start:stop].ravel()
        i = np.repeat(np.arange(start, stop), k)
        d = position[i] - position[j]
        g = _pair_kernel(d, normal[j], radius[j])
        same_side = np.einsum("ij,ij->i", normal[i], normal[j]) > SAME_SIDE_COS
        w[start:stop] = np.where(same_side, g, 0.0).reshape(stop - start, k)
    return w


def _as_arrays(position, normal, radius):
    position = np.asarray(position, np.float64).reshape(-1, 3)
    normal = np.asarray(normal, np.float32).reshape(-1, 3)
    radius = np.asarray(radius, np.float64).reshape(-1)
    return position, normal, radius


def kernel_sum_at_centres(
    position: np.ndarray,
    normal: np.ndarray,
    radius: np.ndarray,
    area: np.ndarray,
    k: int = AREA_NEIGHBOURS,
) -> np.ndarray:
    """(N,) S_k = Σ_j A_j Ĝ_j(p_k) over p_k's k nearest neighbours (itself included) on the
    same side (n_j . n_k > 0.5). The quantity the area-weight iteration drives to 1."""
    position, normal, radius = _as_arrays(position, normal, radius)
    if len(position) == 0:
        return np.zeros(0)
    idx = _neighbour_lists(position, k, None)
    w = _centre_kernel_matrix(position, normal, radius, idx)
    area = np.asarray(area, np.float64).reshape(-1)
    return np.einsum("ij,ij->i", w, area[idx], dtype=np.float64)


def _isolated_area(radius: np.ndarray) -> np.ndarray:
    """The weight of a surfel alone: Ĝ(0) = 1 / (2 pi sigma^2 M), so A = 2 pi sigma^2 M makes
    its own centre sum to 1 (its disc's area, scaled by the truncated mass M)."""
    sigma = SIGMA_PER_RADIUS * radius
    return 2.0 * np.pi * sigma**2 * KERNEL_TRUNCATED_MASS


def area_weights(
    position: np.ndarray,
    normal: np.ndarray,
    radius: np.ndarray,
    k: int = AREA_NEIGHBOURS,
    iterations: int = 12,
    *,
    neighbours: np.ndarray | None = None,
) -> np.ndarray:
    """(N,) float32 finite positive area weights A with Σ_j A_j Ĝ_j(p_k) ≈ 1 at every centre.

    Start from A = 1 / S(A=1) (each surfel takes its share of the local kernel density), then
    ``iterations`` damped steps A <- A * S(A)^-0.7. The k-NN lists and kernel values are computed
    once; each step is a gather and a row sum. A surfel whose sum is 0 — possible only for a
    zero radius, whose kernel is empty — gets the isolated-disc area 2 pi sigma^2 M, or, for a
    zero radius, the median weight of the others (it covers nothing, but stays finite and
    positive).

    ``neighbours``: optional (N, >= k) k-NN indices from ``estimate.knn`` (nearest first, itself
    included), so that a loader estimating normals and radii too queries the tree only once.
    """
    position, normal, radius = _as_arrays(position, normal, radius)
    n = len(position)
    if n == 0:
        return np.zeros(0, np.float32)
    idx = _neighbour_lists(position, k, neighbours)
    w = _centre_kernel_matrix(position, normal, radius, idx)

    def centre_sums(a: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", w, a[idx], dtype=np.float64)

    s = centre_sums(np.ones(n))
    live = s > 0
    area = np.where(live, 1.0 / np.where(live, s, 1.0), 0.0)
    for _ in range(iterations):
        s = centre_sums(area)
        area = np.where(live, area * np.where(live, s, 1.0) ** -DAMPING, 0.0)
    return _repair(area, radius).astype(np.float32)


def _repair(area: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Replace non-positive or non-finite weights (see ``area_weights``) by documented ones."""
    bad = ~(np.isfinite(area) & (area > 0))
    if not bad.any():
        return area
    fallback = _isolated_area(radius)
    good = ~bad
    median = float(np.median(area[good])) if good.any() else 1.0
    fallback = np.where(np.isfinite(fallback) & (fallback > 0), fallback, median)
    return np.where(bad, fallback, area)


def reconstruct_kernel_sum(
    query_points: np.ndarray,
    position: np.ndarray,
    normal: np.ndarray,
    radius: np.ndarray,
    area: np.ndarray,
) -> np.ndarray:
    """(Q,) Σ_k A_k Ĝ_k(x) at arbitrary points x, with the same kernel as ``area_weights``.

    Measures how close to a partition of unity the weighted kernels are between the centres
    (the ripple that shows up as coverage noise on screen). No same-side test: a query point
    has no normal; the normal-distance cut still keeps distant sheets apart.
    """
    position, normal, radius = _as_arrays(position, normal, radius)
    query = np.asarray(query_points, np.float64).reshape(-1, 3)
    out = np.zeros(len(query))
    if len(query) == 0 or len(position) == 0:
        return out
    area = np.asarray(area, np.float64).reshape(-1)
    # Support of Ĝ_j: tangent distance <= cutoff * sigma_j and normal distance <= radius_j.
    reach = float(np.max(radius)) * np.hypot(KERNEL_CUTOFF_SIGMA * SIGMA_PER_RADIUS, 1.0)
    if reach <= 0:
        return out
    pairs = cKDTree(query).sparse_distance_matrix(cKDTree(position), reach, output_type="ndarray")
    qi = pairs["i"].astype(np.int64)
    pj = pairs["j"].astype(np.int64)
    for start in range(0, len(qi), _BATCH):
        q, j = qi[start : start + _BATCH], pj[start : start + _BATCH]
        g = _pair_kernel(query[q] - position[j], normal[j], radius[j])
        out += np.bincount(q, weights=area[j] * g, minlength=len(query))
    return out
