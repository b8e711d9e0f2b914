"""Normals and radii of bare point samples, estimated from their k nearest neighbours.

A surfel PLY may carry only positions (DESIGN §2). The renderer needs, per point, a unit normal
that is *consistently* oriented (back-face handling and the same-surface test compare normals)
and a disc radius that covers the surface without holes. Both come from the local k-NN
neighbourhood; everything is vectorised over points so that millions of samples load in seconds.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

from dofsplat.errors import warn

#: Points per batch when gathering neighbourhoods: bounds the (batch, k, 3) temporaries to a few
#: tens of MB whatever N is.
_BATCH = 1 << 17
#: Added to every MST edge weight: a zero weight would be a *missing* edge in a sparse graph.
_MST_EPS = 1e-6
#: Nearest neighbours (besides the point) that form the graph over which orientation is
#: propagated. Hoppe et al. use ~8; the MST's cost grows with the edge count (16 neighbours
#: took 12 s for 1M points, 8 take 3 s) while 8 keep sampled surfaces connected.
ORIENTATION_NEIGHBOURS = 8
#: Disc radius per unit of estimated sample spacing. radius = spacing, with sigma =
#: SIGMA_PER_RADIUS * radius, is what the procedural shapes use and keeps the kernel-sum ripple
#: on a plane jittered by +-0.15 spacing (the shapes' default jitter 0.3) at 1st/99th
#: percentiles ~0.955/1.04 (tests/test_area_weights.py). Rougher sampling needs more: at +-0.3
#: spacing they were 0.88/1.04 with 1.0 and 0.956/1.03 with 1.25 (and 24 area neighbours).
RADIUS_PER_SPACING = 1.0
#: Radius given to a single point, which has no neighbour to measure a spacing from.
LONE_POINT_RADIUS = 1.0


def knn(points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Distances and indices (N, k) of each point's k nearest points, itself included.

    Uses every core (``workers=-1``). ``k`` must be <= N.
    """
    tree = cKDTree(points)
    dist, idx = tree.query(points, k=k, workers=-1)
    return dist.reshape(len(points), k), idx.reshape(len(points), k)


def _pca_normals(points: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Unoriented normals: the eigenvector of the smallest eigenvalue of each neighbourhood's
    covariance (batched ``eigh`` on (B, 3, 3) matrices, no per-point loop)."""
    normals = np.empty((len(points), 3), np.float64)
    for start in range(0, len(points), _BATCH):
        nb = np.take(points, idx[start : start + _BATCH], axis=0)  # (B, k, 3)
        nb -= nb.mean(axis=1, keepdims=True)  # centred: no cancellation far from the origin
        cov = np.matmul(nb.transpose(0, 2, 1), nb)
        _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues
        normals[start : start + _BATCH] = vecs[:, :, 0]
    return normals


def _seed_signs(points: np.ndarray, normals: np.ndarray, labels: np.ndarray, n_comp: int):
    """One seed per connected component and the sign that orients the seed's normal.

    The seed is the component's point with the largest x+y+z: an extreme point of a closed
    surface, where "away from the component centroid" is outward. For an open flat patch that
    direction may lie in the tangent plane (dot ~ 0); then any choice is consistent and we take
    the sign that makes n.(1,1,1) >= 0, so the result is deterministic.
    """
    score = points.sum(axis=1)
    order = np.lexsort((-score, labels))  # by component, then by decreasing score
    first = np.searchsorted(labels[order], np.arange(n_comp))
    seeds = order[first]
    counts = np.bincount(labels, minlength=n_comp).astype(np.float64)
    centroid = (
        np.stack(
            [np.bincount(labels, weights=points[:, a], minlength=n_comp) for a in range(3)], axis=1
        )
        / counts[:, None]
    )
    away = points[seeds] - centroid
    dot = np.einsum("ij,ij->i", away, normals[seeds])
    scale = np.linalg.norm(away, axis=1) + 1e-300
    fallback = normals[seeds].sum(axis=1)
    sign = np.where(np.abs(dot) > 1e-6 * scale, np.sign(dot), np.where(fallback >= 0, 1.0, -1.0))
    return seeds, sign


def _orient_by_mst(points: np.ndarray, normals: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Hoppe-style consistent orientation: propagate signs over the k-NN graph's minimum
    spanning tree with weights 1 - |n_i . n_j| (so the propagation prefers nearly parallel
    neighbours and crosses sharp folds last).

    Every component's seed is attached to one virtual root (index N), so a single breadth-first
    search covers all components. Each tree edge carries the relative sign between child and
    parent; the product of signs up to the root is accumulated by pointer jumping (doubling):
    O(N log N), no per-point Python loop.
    """
    n = len(points)
    rows = np.repeat(np.arange(n), idx.shape[1])
    cols = idx.ravel()
    keep = rows != cols
    rows, cols = rows[keep], cols[keep]
    dots = np.einsum("ij,ij->i", normals[rows], normals[cols])
    weight = np.clip(1.0 - np.abs(dots), 0.0, None) + _MST_EPS
    graph = coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph).tocoo()
    n_comp, labels = connected_components(tree, directed=False)
    seeds, seed_sign = _seed_signs(points, normals, labels, n_comp)

    root = n
    t_rows = np.concatenate([tree.row, np.full(n_comp, root)])
    t_cols = np.concatenate([tree.col, seeds])
    t_w = np.concatenate([tree.data, np.ones(n_comp)])
    forest = coo_matrix((t_w, (t_rows, t_cols)), shape=(n + 1, n + 1)).tocsr()
    _, parent = breadth_first_order(forest, root, directed=False, return_predecessors=True)
    parent[root] = root

    # Relative sign of each node to its parent; a seed's edge to the virtual root carries the
    # seed's own orientation instead.
    own = np.arange(n)
    par = np.where(parent[:n] == root, own, parent[:n])
    rel = np.ones(n + 1)
    rel[:n] = np.where(np.einsum("ij,ij->i", normals, normals[par]) < 0, -1.0, 1.0)
    rel[seeds] = seed_sign
    sign = rel
    while np.any(parent != root):
        sign = sign * sign[parent]
        parent = parent[parent]
    return normals * sign[:n, None]


def orient_towards(points: np.ndarray, normals: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """Flip each normal to face ``viewpoint`` (a scanner or camera position)."""
    to_view = np.asarray(viewpoint, np.float64).reshape(1, 3) - points
    flip = np.einsum("ij,ij->i", normals, to_view) < 0
    return np.where(flip[:, None], -normals, normals)


def normals_from_neighbours(
    points: np.ndarray, idx: np.ndarray, viewpoint: np.ndarray | None = None
) -> np.ndarray:
    """Oriented unit normals (float32) from neighbour lists ``idx`` (N, k+1), nearest first and
    the point itself included, as ``knn`` returns them; see ``estimate_normals``."""
    normals = _pca_normals(points, idx)
    if viewpoint is not None:
        normals = orient_towards(points, normals, viewpoint)
    else:
        normals = _orient_by_mst(points, normals, idx[:, : ORIENTATION_NEIGHBOURS + 1])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals.astype(np.float32)


def estimate_normals(
    points: np.ndarray, k: int = 16, viewpoint: np.ndarray | None = None
) -> np.ndarray:
    """(N, 3) float32 unit normals by PCA over each point and its k nearest neighbours.

    Orientation: towards ``viewpoint`` if given (e.g. the scanner position); otherwise made
    consistent over each connected part of the k-NN graph by minimum-spanning-tree propagation,
    seeded at the part's extreme point whose normal points away from the part's centroid (so a
    closed surface gets outward normals). With fewer than k+1 points, k = N-1 is used; with
    N <= 2 no plane is defined and every normal is (0, 0, 1) (flipped towards ``viewpoint``).
    """
    points = np.asarray(points, np.float64).reshape(-1, 3)
    n = len(points)
    if n <= 2:
        normals = np.tile([0.0, 0.0, 1.0], (n, 1))
        if viewpoint is not None:
            normals = orient_towards(points, normals, viewpoint)
        return normals.astype(np.float32)
    k = min(k, n - 1)
    _, idx = knn(points, k + 1)
    return normals_from_neighbours(points, idx, viewpoint)


def radii_from_kth_distance(d_k: np.ndarray, k: int, source: object = "points") -> np.ndarray:
    """Sample spacing from the distance to the k-th nearest neighbour (a density estimate).

    A disc of radius d_k around the point holds about k samples, so each sample covers an area
    pi d_k^2 / k and the spacing is h = d_k sqrt(pi / k). The radius is RADIUS_PER_SPACING * h
    (see there for the measured ripple). Zero spacing (k or more duplicates of a point) gets the
    median of the positive radii, or 1.0 if there is none, with a warning naming ``source``.
    """
    h = RADIUS_PER_SPACING * np.asarray(d_k, np.float64) * np.sqrt(np.pi / k)
    good = np.isfinite(h) & (h > 0)
    if good.all():
        return h.astype(np.float32)
    if good.any():
        fill = float(np.median(h[good]))
        warn(f"{source}: {np.count_nonzero(~good)} of {len(h)} points have {k} or more "
             "duplicates (no spacing to measure): they get the median spacing of the others")
    else:
        fill = LONE_POINT_RADIUS
        warn(f"{source}: all {len(h)} points coincide (no spacing to measure): the spacing is "
             f"taken as {fill:g} scene unit; give the points a 'radius'")
    return np.where(good, h, fill).astype(np.float32)


def estimate_radii(points: np.ndarray, k: int = 16, source: object = "points") -> np.ndarray:
    """(N,) float32 disc radii proportional to the local sample spacing (see
    ``radii_from_kth_distance``), the radius at which the discs cover the surface.

    With fewer than k+1 points k = N-1 is used; a single point gets radius 1.0 (it has no
    spacing; any positive value renders it as a disc), with a warning naming ``source``.
    """
    points = np.asarray(points, np.float64).reshape(-1, 3)
    n = len(points)
    if n <= 1:
        if n == 1:
            warn(f"{source}: a single point (no spacing to measure): radius "
                 f"{LONE_POINT_RADIUS:g}; give it a 'radius'")
        return np.full(n, LONE_POINT_RADIUS, np.float32)
    k = min(k, n - 1)
    dist, _ = knn(points, k + 1)
    return radii_from_kth_distance(dist[:, k], k, source)
