"""Procedural surfel shapes: plane, sphere and box, for scenes that need no PLY file.

Every shape is returned in **model space** (centred at the origin), with unit outward normals,
linear colours, alpha 1, ``radius = spacing`` (DESIGN §3: radius ≈ spacing is what the kernel
overlap and the ripple figures assume) and partition-of-unity area weights from
:func:`dofsplat.surfels.area.area_weights`. Sampling is deterministic: the only randomness (grid
jitter, the sphere's azimuth offset) comes from ``numpy.random.default_rng(seed)``, so the same
parameters always give the same surfels, and the same image.

Checker patterns (``pattern="checker"``) are evaluated in model space, so they move with the
model's transform:

- plane: parity of ``floor(x / s) + floor(z / s)``, ``s = pattern_scale`` in scene units;
- box: parity of ``floor(x / s) + floor(y / s) + floor(z / s)`` (a solid 3-D checker, which is a
  2-D checker on every face), ``s`` in scene units;
- sphere: parity of ``floor(longitude / s) + floor(latitude / s)``, ``s`` in **radians**
  (longitude = atan2(z, x) about the +y axis, latitude = asin(y / r)); pick ``s`` dividing 2π
  (the default π/8 does) or the cells meet unevenly at longitude ±π.

Even parity takes ``color``, odd parity ``color2``.
"""

import math
from collections.abc import Callable, Sequence

import numpy as np

from dofsplat.constants import KERNEL_CUTOFF_SIGMA, SIGMA_PER_RADIUS
from dofsplat.surfels import Surfels
from dofsplat.surfels.area import area_weights

Color = tuple[float, float, float]

#: Default colours (linear RGB): a light and a dark grey, a clearly visible checker.
DEFAULT_COLOR: Color = (0.8, 0.8, 0.8)
DEFAULT_COLOR2: Color = (0.1, 0.1, 0.1)
#: Default shape sizes (scene units).
DEFAULT_PLANE_SIZE: tuple[float, float] = (1.0, 1.0)
DEFAULT_BOX_SIZE: tuple[float, float, float] = (1.0, 1.0, 1.0)
DEFAULT_SPHERE_RADIUS = 0.5
#: Without an explicit spacing, a shape gets about this many surfels whatever its size or kind
#: (spacing = sqrt(surface area / DEFAULT_SHAPE_SURFELS)): a predictable cost, and fine enough
#: for a shape that fills a few hundred pixels. Scenes that care set ``spacing``.
DEFAULT_SHAPE_SURFELS = 20_000
#: Refuse shapes above this many surfels: a typo in ``spacing`` must give an error, not an
#: out-of-memory crash.
MAX_SHAPE_SURFELS = 20_000_000
#: Default grid jitter, as a fraction of the spacing (offsets are uniform in ±jitter·spacing/2,
#: so samples never leave their grid cell for jitter <= 1). Some jitter avoids the regular
#: grid's moiré against the pixel grid.
DEFAULT_JITTER = 0.3
#: Default checker cell on the sphere, in radians (16 cells around, 8 from pole to pole).
DEFAULT_SPHERE_PATTERN_SCALE = math.pi / 8
#: Default checker cell on planes and boxes, as a fraction of the largest extent.
DEFAULT_PATTERN_CELLS = 8
PATTERNS = ("checker",)


def default_spacing(surface_area: float) -> float:
    """The spacing that gives a shape of this area about ``DEFAULT_SHAPE_SURFELS`` surfels."""
    return math.sqrt(surface_area / DEFAULT_SHAPE_SURFELS)


def plane(
    size: Sequence[float] = DEFAULT_PLANE_SIZE,
    spacing: float | None = None,
    color: Sequence[float] = DEFAULT_COLOR,
    pattern: str | None = None,
    color2: Sequence[float] = DEFAULT_COLOR2,
    pattern_scale: float | None = None,
    jitter: float = DEFAULT_JITTER,
    seed: int = 0,
) -> Surfels:
    """A ``size = (w, d)`` rectangle in the xz plane (y = 0), normal +y, centred at the origin.

    A jittered grid of ceil(w / spacing) x ceil(d / spacing) samples: the grid step never
    exceeds ``spacing``, so discs of radius ``spacing`` cover it without holes. The area
    weights are those of the grid continued past the border (:func:`_ghost_ring`), so the
    coverage falls to 1/2 on the rectangle's edge. ``pattern_scale`` defaults to max(w, d) / 8.
    """
    w, d = _positive_floats(size, 2, "size")
    spacing = _spacing(spacing, w * d)
    _check_count(_grid_count(w, d, spacing))
    rng = np.random.default_rng(seed)
    u, v = _jittered_grid(w, d, spacing, jitter, rng)
    gu, gv = _ghost_ring(w, d, spacing, jitter, _ghost_rng(seed))
    position = np.stack([u, np.zeros_like(u), v], axis=1)
    ghosts = np.stack([gu, np.zeros_like(gu), gv], axis=1)
    normal = np.broadcast_to(np.array([0.0, 1.0, 0.0]), position.shape)
    scale = _pattern_scale(pattern_scale, max(w, d) / DEFAULT_PATTERN_CELLS)
    parity = _checker_parity(position[:, [0, 2]], scale)
    return _finish(position, normal, spacing, color, pattern, color2, parity,
                   ghosts=(ghosts, np.broadcast_to(normal[:1], ghosts.shape)))


def sphere(
    radius: float = DEFAULT_SPHERE_RADIUS,
    spacing: float | None = None,
    color: Sequence[float] = DEFAULT_COLOR,
    pattern: str | None = None,
    color2: Sequence[float] = DEFAULT_COLOR2,
    pattern_scale: float | None = None,
    seed: int = 0,
) -> Surfels:
    """A sphere of ``radius`` centred at the origin, sampled by a Fibonacci spiral.

    N = round(4 pi r^2 / spacing^2) points (at least 4), so each covers about spacing^2 of the
    surface; the spiral runs from pole to pole along y, with a seeded random azimuth offset.
    ``pattern_scale`` is the checker cell in radians (default π/8).
    """
    (r,) = _positive_floats([radius], 1, "radius")
    area = 4.0 * math.pi * r * r
    spacing = _spacing(spacing, area)
    n = max(4, round(area / spacing**2))
    _check_count(n)
    rng = np.random.default_rng(seed)
    i = np.arange(n, dtype=np.float64) + 0.5
    y = 1.0 - 2.0 * i / n
    ring = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    golden_angle = math.pi * (3.0 - math.sqrt(5.0))
    phi = i * golden_angle + rng.uniform(0.0, 2.0 * math.pi)
    normal = np.stack([ring * np.cos(phi), y, ring * np.sin(phi)], axis=1)
    position = r * normal
    scale = _pattern_scale(pattern_scale, DEFAULT_SPHERE_PATTERN_SCALE)
    longitude = np.arctan2(normal[:, 2], normal[:, 0])
    latitude = np.arcsin(np.clip(normal[:, 1], -1.0, 1.0))
    parity = _checker_parity(np.stack([longitude, latitude], axis=1), scale)
    return _finish(position, normal, spacing, color, pattern, color2, parity)


def box(
    size: Sequence[float] = DEFAULT_BOX_SIZE,
    spacing: float | None = None,
    color: Sequence[float] = DEFAULT_COLOR,
    pattern: str | None = None,
    color2: Sequence[float] = DEFAULT_COLOR2,
    pattern_scale: float | None = None,
    jitter: float = DEFAULT_JITTER,
    seed: int = 0,
) -> Surfels:
    """An axis-aligned box of ``size = (w, h, d)`` centred at the origin: six jittered grids.

    Each face is sampled like :func:`plane` and carries its outward normal. Surfels near an edge
    belong to one face only; their discs reach over the edge by up to ``spacing``, which keeps
    the silhouette closed. Unlike :func:`plane`'s, the faces' area weights are found without
    ghost samples: each face's coverage then reaches past its edges (its 1/2 crossing 0.28
    spacing out), which closes the creases, where a face seen at a grazing angle has too short a
    projected tail to complement its neighbour's (with ghost samples 4-10 % of what lies behind
    showed along the default scene's box edges, and the chessboard's `accum` lost 0.5 dB against
    the ray-traced truth). ``pattern_scale`` defaults to max(w, h, d) / 8.
    """
    extent = np.array(_positive_floats(size, 3, "size"))
    faces_area = 2.0 * (extent[0] * extent[1] + extent[1] * extent[2] + extent[0] * extent[2])
    spacing = _spacing(spacing, float(faces_area))
    counts = [_grid_count(extent[a], extent[b], spacing) for a, b in ((1, 2), (0, 2), (0, 1))]
    _check_count(2 * sum(counts))
    rng = np.random.default_rng(seed)
    positions, normals = [], []
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        for sign in (1.0, -1.0):
            u, v = _jittered_grid(extent[a], extent[b], spacing, jitter, rng)
            p = np.empty((len(u), 3))
            p[:, a], p[:, b], p[:, axis] = u, v, sign * extent[axis] / 2.0
            n = np.zeros_like(p)
            n[:, axis] = sign
            positions.append(p)
            normals.append(n)
    position, normal = np.concatenate(positions), np.concatenate(normals)
    scale = _pattern_scale(pattern_scale, float(extent.max()) / DEFAULT_PATTERN_CELLS)
    parity = _checker_parity(position, scale)
    return _finish(position, normal, spacing, color, pattern, color2, parity)


#: Shape name (the TOML ``shape`` key) -> generator.
SHAPES: dict[str, Callable[..., Surfels]] = {"plane": plane, "sphere": sphere, "box": box}


def make_shape(name: str, **params: object) -> Surfels:
    """Build the shape called ``name`` (a key of ``SHAPES``) with keyword ``params``."""
    try:
        generator = SHAPES[name]
    except KeyError:
        raise ValueError(f"unknown shape {name!r}; expected one of {sorted(SHAPES)}") from None
    return generator(**params)


# --- helpers -----------------------------------------------------------------------------------


def _positive_floats(values: Sequence[float], n: int, what: str) -> tuple[float, ...]:
    """Check a size-like argument early, so a bad call fails here and not deep in NumPy."""
    out = tuple(float(x) for x in values)
    if len(out) != n or not all(math.isfinite(x) and x > 0 for x in out):
        raise ValueError(f"{what} must be {n} finite numbers > 0 (got {list(values)})")
    return out


def _spacing(spacing: float | None, surface_area: float) -> float:
    if spacing is None:
        return default_spacing(surface_area)
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite number > 0 (got {spacing})")
    return float(spacing)


def _pattern_scale(scale: float | None, default: float) -> float:
    if scale is None:
        return default
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"pattern_scale must be a finite number > 0 (got {scale})")
    return float(scale)


def _grid_count(w: float, d: float, spacing: float) -> int:
    return math.ceil(w / spacing) * math.ceil(d / spacing)


def _check_count(n: int) -> None:
    if n > MAX_SHAPE_SURFELS:
        raise ValueError(
            f"the spacing would make {n} surfels, more than {MAX_SHAPE_SURFELS}; "
            "use a larger spacing"
        )


def _jittered_grid(
    w: float, d: float, spacing: float, jitter: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a ceil(w/spacing) x ceil(d/spacing) grid over [-w/2, w/2] x [-d/2, d/2],
    each moved by a uniform offset of at most jitter * step / 2 per axis (and clipped to the
    rectangle, so a shape never grows past its size)."""
    if not (0.0 <= jitter <= 1.0):
        raise ValueError(f"jitter must be in [0, 1] (got {jitter})")
    nu, nv = math.ceil(w / spacing), math.ceil(d / spacing)
    du, dv = w / nu, d / nv
    u, v = np.meshgrid((np.arange(nu) + 0.5) * du - w / 2, (np.arange(nv) + 0.5) * dv - d / 2)
    u, v = _jitter(u.ravel(), v.ravel(), du, dv, jitter, rng)
    return np.clip(u, -w / 2, w / 2), np.clip(v, -d / 2, d / 2)


def _jitter(u: np.ndarray, v: np.ndarray, du: float, dv: float, jitter: float,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres moved by a uniform offset of at most jitter * step / 2 per axis."""
    return (u + rng.uniform(-0.5, 0.5, u.shape) * jitter * du,
            v + rng.uniform(-0.5, 0.5, v.shape) * jitter * dv)


def _ghost_rng(seed: int) -> np.random.Generator:
    """The ghost samples' own stream: the shape's samples stay those of ``seed`` alone."""
    return np.random.default_rng([seed, 1])


def _ghost_ring(
    w: float, d: float, spacing: float, jitter: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The jittered grid of :func:`_jittered_grid` continued past the rectangle's border, as
    far as a border sample's kernel reaches (KERNEL_CUTOFF_SIGMA sigmas of a radius-``spacing``
    kernel): the samples outside [-w/2, w/2] x [-d/2, d/2] only.

    They only take part in the area-weight iteration. Without them a border sample's weight
    grows until its own centre sums to 1, which moved the coverage's 1/2 crossing 0.28 spacing
    outside the edge and made a plane's total weight 6.5 % more than its area; with them the
    crossing is on the edge and the total is the area (0.996 on a jittered 20 x 20 plane).
    """
    nu, nv = math.ceil(w / spacing), math.ceil(d / spacing)
    du, dv = w / nu, d / nv
    reach = KERNEL_CUTOFF_SIGMA * SIGMA_PER_RADIUS * spacing
    mu, mv = math.ceil(reach / du), math.ceil(reach / dv)
    iu, iv = np.meshgrid(np.arange(-mu, nu + mu), np.arange(-mv, nv + mv))
    outside = ((iu < 0) | (iu >= nu) | (iv < 0) | (iv >= nv)).ravel()
    u = (iu.ravel()[outside] + 0.5) * du - w / 2
    v = (iv.ravel()[outside] + 0.5) * dv - d / 2
    return _jitter(u, v, du, dv, jitter, rng)


def _checker_parity(coords: np.ndarray, scale: float) -> np.ndarray:
    """Parity (0 or 1) of the sum of floor(coord / scale) over the given coordinate columns."""
    cells = np.floor(coords / scale).astype(np.int64)
    return (cells.sum(axis=1) % 2).astype(bool)


def _finish(
    position: np.ndarray,
    normal: np.ndarray,
    spacing: float,
    color: Sequence[float],
    pattern: str | None,
    color2: Sequence[float],
    odd: np.ndarray,
    ghosts: tuple[np.ndarray, np.ndarray] | None = None,
) -> Surfels:
    """Colour the samples, attach radius = spacing and the partition-of-unity area weights
    (found over the samples and the ``ghosts``' (positions, normals), whose own weights are
    dropped)."""
    if pattern not in (None, *PATTERNS):
        raise ValueError(f"pattern must be None or one of {PATTERNS} (got {pattern!r})")
    n = len(position)
    rgb = np.empty((n, 3), np.float32)
    rgb[:] = np.asarray(color, np.float32)
    if pattern == "checker":
        rgb[odd] = np.asarray(color2, np.float32)
    normal = np.ascontiguousarray(normal, np.float64)
    weighed_position, weighed_normal = position, normal
    if ghosts is not None:  # the ghost samples take part; their own weights are dropped
        weighed_position = np.concatenate([position, ghosts[0]])
        weighed_normal = np.concatenate([normal, ghosts[1]])
    # The shapes shape their own borders (a plane's ghost ring, a box's faces deliberately
    # reaching over their creases, a sphere without any): no border rule on top.
    area = area_weights(weighed_position, weighed_normal,
                        np.full(len(weighed_position), spacing, np.float32), borders=False)[:n]
    radius = np.full(n, spacing, np.float32)
    return Surfels(position, normal, radius, rgb, np.ones(n, np.float32), area)
