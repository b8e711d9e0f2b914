"""Area weights that make the surfels' object-space kernels a partition of unity (DESIGN §3).

Each surfel j carries a truncated, renormalised tangent-plane Gaussian Ĝ_j (sigma_j =
SIGMA_PER_RADIUS * radius_j, cut at KERNEL_CUTOFF_SIGMA sigmas, divided by the mass inside the
cut so it still integrates to 1). With area weights A_j chosen so that Σ_j A_j Ĝ_j ≈ 1 on the
surface, the screen-space sum Σ rho is the pixel's coverage whatever the view, blur or LOD level.

The weights are found at load time by a damped fixed-point iteration on the kernel sums at the
surfel centres, over a neighbour list built once: O(N k) per iteration. A surfel on the border
of an open surface (a scan's edge) has only about half a neighbourhood, so driving its centre
sum to 1 would double its weight; it takes its inner neighbours' weight instead, as do the
surfels of a band inside it, whose kernels reach past the edge too.
"""

import numpy as np
from scipy.spatial import cKDTree

from dofsplat import progress
from dofsplat.constants import KERNEL_CUTOFF_SIGMA, KERNEL_TRUNCATED_MASS, SIGMA_PER_RADIUS
from dofsplat.surfels import tangent_frame

#: Neighbours j count towards S_k only when n_j . n_k exceeds this: the other side of a thin
#: sheet, or a fold, must not dilute the weights of this side.
SAME_SIDE_COS = 0.5
#: Damping exponent of the iteration A <- A * S^-DAMPING (the prototype's value, DESIGN §3).
#: On a plane jittered by ±0.15 spacing the largest interior |S - 1| after 0 / 4 / 12 steps
#: was 0.086 / 0.039 / 0.023 (undamped, 1.0: 0.086 / 0.034 / 0.018; it did not oscillate there,
#: the damping is a safety margin for rougher samplings).
DAMPING = 0.7
#: Neighbours (itself included) over which the centre sums run. They must cover the kernel's
#: support, pi (KERNEL_CUTOFF_SIGMA * SIGMA_PER_RADIUS * radius)^2 / spacing^2 ~ 14 samples at
#: radius = spacing. Radii much larger than the spacing need more (at 1.25 spacing, 16 left
#: the mean coverage at 1.03 on a jittered plane, 24 at 0.998).
AREA_NEIGHBOURS = 16
#: Rows whose k nearest neighbours include surfels that cannot contribute look this many
#: times further.
WIDE_FACTOR = 3
#: A surfel is on a border when its contributing neighbours leave a gap wider than this angle
#: around it in its tangent plane (PCL's boundary estimation uses the same test): inside a
#: jittered plane the widest gap among 15 neighbours stays below 72 degrees, on a straight
#: border it is 180, at a convex corner more (the test costs 1.9 s on 10^6 surfels, beside
#: 22.6 s for their kernels). Border surfels take the kernel-weighted mean weight of their
#: inner neighbours instead of the centre-sum update, so the coverage falls to about one half
#: on the true edge, half a spacing beyond the last samples. On a jittered 60 x 60 plane (row
#: 0 on the edge): without this, rows 0 / 1 / 2 weighed 2.12 / 0.64 / 1.03 of the inner
#: weight, the coverage on the true edge was 0.80 (its one-half crossing half a spacing outside
#: it) and the total weight 4.6 % above the area; with it 1.04 / 1.03 / 0.93, 0.44 and +0.1 %
#: (90 degrees the same; 160 degrees 1.12 / 1.00 / 0.93, 0.47, +0.5 %). A centroid test (the
#: neighbours' centroid off the surfel by over a quarter of their mean distance) marked 10 % of
#: a jittered plane's inner surfels too, whose centre sums then strayed by up to 7 %.
BORDER_GAP_RADIANS = 0.75 * np.pi
#: The border band: inner surfels with a border surfel among this many nearest neighbours
#: (itself included). Their centre sums miss the kernels beyond the edge too, so the iteration
#: would raise them; they take the mean weight of the inner surfels beyond the band instead,
#: and the border surfels then that of the band and those. Without the band the milk carton's
#: RGB-D scan covered 1.06-1.14 in a pinhole view along its near edge (1.05 inside), so its
#: blurred edges were 1.1x as bright as the lens's. Fast vs accum 256 at 200x150 (each with its
#: own weights; the postfilter in brackets), without / with bands of 4, 7 and 12: milk carton
#: 48.87 (48.97) / 49.65 (49.11), 49.67 (49.00), 49.75 (48.89); with 7 / 12, chameleon 42.11 ->
#: 42.27 / 42.01, igea 43.50 -> 43.51 / 43.47, bunnies 42.18 -> 42.22 / 42.24. On a jittered
#: plane the coverage from one spacing inside its edge on peaks at 1.04 without the band, 1.02
#: with 7 and 1.07 with 12 (the border's larger k-NN radii).
BORDER_BAND_NEIGHBOURS = 7
#: Pairs per batch when evaluating kernels: bounds the temporaries whatever N is.
_BATCH = 1 << 21


def _kernel(d: np.ndarray, normal_j: np.ndarray, radius_j: np.ndarray):
    """Ĝ_j(p_j + d) for offsets d (..., 3) from surfel j's centre, with j's normal and radius
    (broadcast). Returns (value, in_slab), in_slab = |d . n_j| <= radius_j.

    The offset is projected onto j's tangent plane; points further than radius_j off that plane
    get 0, so two sheets close in space do not add up. A zero radius is a zero-width kernel and
    contributes nothing (rather than a division by zero). Offsets are small, so float32 keeps
    full relative precision and halves the memory traffic.
    """
    d = np.asarray(d, np.float32)
    normal_j = np.asarray(normal_j, np.float32)
    radius_j = np.asarray(radius_j, np.float32)
    along = np.einsum("...c,...c->...", d, normal_j)
    tangent_sq = np.maximum(np.einsum("...c,...c->...", d, d) - along * along, 0.0)
    var = np.float32(SIGMA_PER_RADIUS**2) * radius_j * radius_j
    in_slab = np.abs(along) <= radius_j
    ok = in_slab & (var > 0) & (tangent_sq <= np.float32(KERNEL_CUTOFF_SIGMA**2) * var)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        value = np.exp(-0.5 * tangent_sq / var) / (
            np.float32(2.0 * np.pi * KERNEL_TRUNCATED_MASS) * var
        )
    return np.where(ok, value, np.float32(0.0)), in_slab


def _centre_kernels(
    position: np.ndarray, normal: np.ndarray, radius: np.ndarray, rows: np.ndarray, idx: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For i = rows[m], j = idx[m, c]: W = Ĝ_j(p_i) if j is on i's side (n_j . n_i >
    SAME_SIDE_COS) else 0, and whether j can contribute at all (on i's side and i in j's slab).
    Both (M, k) float32 / bool, computed in row batches."""
    w = np.empty(idx.shape, np.float32)
    useful = np.empty(idx.shape, bool)
    per_batch = max(1, _BATCH // max(1, idx.shape[1]))
    for start in range(0, len(idx), per_batch):
        i = rows[start : start + per_batch]
        nb = idx[start : start + per_batch]
        n_j = np.take(normal, nb, axis=0)
        d = position[i, None, :] - np.take(position, nb, axis=0)  # (B, k, 3), float64 first
        g, in_slab = _kernel(d, n_j, np.take(radius, nb))
        same = np.einsum("bkc,bc->bk", n_j, normal[i]) > SAME_SIDE_COS
        w[start : start + per_batch] = np.where(same, g, np.float32(0.0))
        useful[start : start + per_batch] = same & in_slab
    return w, useful


def _neighbour_kernels(
    position: np.ndarray,
    normal: np.ndarray,
    radius: np.ndarray,
    k: int,
    neighbours: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour lists idx (N, k), itself included, and W (N, k) = the kernels at the centres.

    Starts from the first k columns of ``neighbours`` when the caller has them (one k-NN query
    shared with the estimators), else from a query. Rows where some of those k cannot contribute
    (the other face of a thin plate, a crease, a parallel sheet nearby) would sum over too few
    kernels: on a plate 0.3 spacing thick the weights came out up to 27 % too large. Those rows
    alone are re-queried with WIDE_FACTOR * k neighbours, of which the k nearest contributing
    ones are kept.
    """
    n = len(position)
    k = max(1, min(k, n))
    tree = None
    if neighbours is not None and neighbours.shape[1] >= k:
        idx = np.array(neighbours[:, :k])
    else:
        tree = cKDTree(position)
        idx = tree.query(position, k=k, workers=-1)[1].reshape(n, k)
    idx = idx.astype(np.int64 if n > np.iinfo(np.int32).max else np.int32)
    w, useful = _centre_kernels(position, normal, radius, np.arange(n), idx)
    short = np.flatnonzero(~useful.all(axis=1))
    k_wide = min(n, WIDE_FACTOR * k)
    if len(short) == 0 or k_wide <= k:
        return idx, w
    tree = cKDTree(position) if tree is None else tree
    per_batch = max(1, _BATCH // k_wide)
    for start in range(0, len(short), per_batch):
        rows = short[start : start + per_batch]
        wide = tree.query(position[rows], k=k_wide, workers=-1)[1].reshape(len(rows), k_wide)
        w_wide, useful_wide = _centre_kernels(position, normal, radius, rows, wide)
        keep = np.argsort(~useful_wide, axis=1, kind="stable")[:, :k]  # nearest useful first
        idx[rows] = np.take_along_axis(wide, keep, axis=1)
        w[rows] = np.take_along_axis(w_wide, keep, axis=1)
    return idx, w


def _border_rows(position: np.ndarray, normal: np.ndarray, idx: np.ndarray,
                 w: np.ndarray) -> np.ndarray:
    """(N,) bool: surfels whose contributing neighbours (W > 0, itself excluded) leave a gap
    wider than BORDER_GAP_RADIANS around it in its tangent plane (see BORDER_GAP_RADIANS).
    Computed in row batches."""
    border = np.zeros(len(idx), bool)
    per_batch = max(1, _BATCH // max(1, idx.shape[1]))
    for start in range(0, len(idx), per_batch):
        rows = slice(start, start + per_batch)
        d = np.take(position, idx[rows], axis=0) - position[rows, None, :]
        t1, t2 = tangent_frame(normal[rows])
        angle = np.arctan2(np.einsum("bkc,bc->bk", d, t2), np.einsum("bkc,bc->bk", d, t1))
        use = w[rows] > 0
        use[:, 0] = False  # the surfel itself (its own nearest neighbour)
        # Unused neighbours repeat a used one's angle, so they open no gap of their own.
        some = np.max(np.where(use, angle, -np.pi), axis=1, keepdims=True)
        angle = np.sort(np.where(use, angle, some), axis=1)
        gaps = np.diff(angle, axis=1, append=angle[:, :1] + 2 * np.pi)
        border[rows] = (gaps.max(axis=1) > BORDER_GAP_RADIANS) & (use.sum(axis=1) > 1)
    return border


def _border_band(idx: np.ndarray, border: np.ndarray) -> np.ndarray:
    """(N,) bool: the inner surfels with a border surfel among their BORDER_BAND_NEIGHBOURS
    nearest neighbours (see BORDER_BAND_NEIGHBOURS)."""
    if not border.any():
        return np.zeros_like(border)
    return border[idx[:, 1:BORDER_BAND_NEIGHBOURS]].any(axis=1) & ~border


def _inner_neighbour_weights(area: np.ndarray, idx: np.ndarray, w: np.ndarray,
                             replaced: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """``area`` with each ``replaced`` surfel's weight replaced by the kernel-weighted mean of
    its neighbours' among ``sources``; one without any keeps its own. Without replaced surfels
    (a closed surface, or ``borders=False``) ``area`` itself, uncopied."""
    rows = np.flatnonzero(replaced)
    if len(rows) == 0:
        return area
    nb = idx[rows]
    kernel = np.where(sources[nb], w[rows], np.float32(0.0))
    total = kernel.sum(axis=1, dtype=np.float64)
    mean = (kernel * np.asarray(area, np.float32)[nb]).sum(axis=1, dtype=np.float64)
    out = np.array(area, np.float64)
    has = total > 0
    out[rows[has]] = mean[has] / total[has]
    return out


def _row_sums(w: np.ndarray, idx: np.ndarray, area: np.ndarray) -> np.ndarray:
    """S_i = Σ_m W[i, m] A[idx[i, m]] (float32 products, float64 sums: ~6x faster than a
    float64 einsum on 1M x 16, and the weights need no more than float32)."""
    a = np.asarray(area, np.float32).reshape(-1)
    return (w * a[idx]).sum(axis=1, dtype=np.float64)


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
    """(N,) S_k = Σ_j A_j Ĝ_j(p_k) over p_k's k nearest neighbours on its side (n_j . n_k >
    0.5; itself included). The quantity the area-weight iteration drives to 1."""
    position, normal, radius = _as_arrays(position, normal, radius)
    if len(position) == 0:
        return np.zeros(0)
    idx, w = _neighbour_kernels(position, normal, radius, k, None)
    return _row_sums(w, idx, area)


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
    borders: bool = True,
) -> np.ndarray:
    """(N,) float32 finite positive area weights A with Σ_j A_j Ĝ_j(p_k) ≈ 1 at every centre.

    Start from A = 1 / S(A=1) (each surfel takes its share of the local kernel density), then
    ``iterations`` damped steps A <- A * S(A)^-0.7, after each of which the border band
    (``_border_band``) takes its inner neighbours' mean weight and the border surfels
    (``_border_rows``) then that of the band and the inner ones. The k-NN lists, kernel values
    and border are computed once; each step is a gather and a row sum. A surfel whose sum is
    0 — possible only for a zero radius, whose kernel is empty — gets the isolated-disc area
    2 pi sigma^2 M, or, for a zero radius, the median weight of the others (it covers nothing,
    but stays finite and positive).

    ``neighbours``: optional (N, >= k) k-NN indices from ``estimate.knn`` (nearest first, itself
    included), so that a loader estimating normals and radii too queries the tree only once.
    ``borders``: False leaves border surfels to the centre-sum update like the rest (for sample
    sets that shape their borders themselves, as the procedural shapes do).
    """
    position, normal, radius = _as_arrays(position, normal, radius)
    n = len(position)
    if n == 0:
        return np.zeros(0, np.float32)
    with progress.bar(iterations + 2, f"area weights of {n} surfels", unit="step") as steps:
        idx, w = _neighbour_kernels(position, normal, radius, k, neighbours)
        border = _border_rows(position, normal, idx, w) if borders else np.zeros(n, bool)
        band = _border_band(idx, border)
        inner = ~(border | band)
        steps.update()

        def centre_sums(a: np.ndarray) -> np.ndarray:
            sums = _row_sums(w, idx, a)
            steps.update()
            return sums

        s = centre_sums(np.ones(n))
        live = s > 0
        area = np.where(live, 1.0 / np.where(live, s, 1.0), 0.0)
        for _ in range(iterations):
            s = centre_sums(area)
            area = np.where(live, area * np.where(live, s, 1.0) ** -DAMPING, 0.0)
            area = _inner_neighbour_weights(area, idx, w, band, inner)
            area = _inner_neighbour_weights(area, idx, w, border, ~border)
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
        g, _ = _kernel(query[q] - position[j], normal[j], radius[j])
        out += np.bincount(q, weights=area[j] * g, minlength=len(query))
    return out


#: Neighbours (itself included) over which a surfel's plane deviation is measured.
DEVIATION_NEIGHBOURS = AREA_NEIGHBOURS
#: Rows per k-NN batch of ``plane_deviation``.
_DEVIATION_BATCH = 1 << 16


def plane_deviation(position: np.ndarray, normal: np.ndarray,
                    k: int = DEVIATION_NEIGHBOURS) -> np.ndarray:
    """(N,) float32 each surfel's plane deviation delta (scene units): over its k nearest
    neighbours j on its side (n_j . n_i > SAME_SIDE_COS), the largest distance of j's centre
    off i's tangent plane or of i's centre off j's, max(|n_i . d|, |n_j . d|), d = p_j - p_i
    (the second term carries j's normal noise). A plane jittered in its plane gives 0, a
    sphere the sag of its neighbours' ring, a scan its normals' and positions' noise. The layer
    peel's tangent-plane range (splat.vert) grows with it: neighbouring splats' planes at one
    pixel disagree by about this much."""
    position = np.asarray(position, np.float64).reshape(-1, 3)
    normal = np.asarray(normal, np.float64).reshape(-1, 3)
    n = len(position)
    out = np.zeros(n, np.float32)
    k = min(k, n)
    if k <= 1:
        return out
    tree = cKDTree(position)
    for start in range(0, n, _DEVIATION_BATCH):
        rows = slice(start, start + _DEVIATION_BATCH)
        idx = tree.query(position[rows], k=k, workers=-1)[1]
        d = position[idx] - position[rows, None, :]
        n_i = normal[rows]
        n_j = normal[idx]
        off = np.maximum(np.abs(np.einsum("bkc,bc->bk", d, n_i)),
                         np.abs(np.einsum("bkc,bkc->bk", d, n_j)))
        same = np.einsum("bkc,bc->bk", n_j, n_i) > SAME_SIDE_COS
        out[rows] = np.where(same, off, 0.0).max(axis=1)
    return out
