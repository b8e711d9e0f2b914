"""Procedural sample captures: a checkered floor, a sphere and a box covered in flat anisotropic
Gaussians, as a Gaussian-splatting capture of such a scene would hold them, written in each
format (``tools/make_captures.py`` writes the committed ``scenes/captures/`` files).

Every Gaussian lies in its surface: the rotation's third axis is the surface normal, the first
two are turned by a random angle in the tangent plane; the two in-plane scales keep the area
σ² of a round one but are elongated up to 3:1; the third is FLAT_RATIO·σ in the 3DGS file
(flat but not degenerate) and 0 in the 2DGS one. Colours are display (sRGB-encoded) values of
degree 1: each splat is brightest seen head-on and dimmer towards grazing (SHEEN). Opacities are
mostly near 1, some lower. Everything is drawn from ``numpy.random.default_rng(seed)``, so a
seed always gives the same capture, and the same bytes.
"""

import math
from pathlib import Path

import numpy as np

from dofsplat.captures import Capture
from dofsplat.captures.files import write_capture
from dofsplat.captures.rotation import matrix_to_quaternion
from dofsplat.captures.sh import display_to_dc
from dofsplat.colour import linear_to_srgb
from dofsplat.constants import SIGMA_PER_RADIUS
from dofsplat.surfels import Surfels, tangent_frame

#: About this many splats (< 1 MB as a degree-1 3DGS PLY: 104 bytes a splat).
SAMPLE_SPLATS = 8000
SAMPLE_SEED = 0
#: File names of the samples, by format.
SAMPLE_FILES = {"3dgs": "sample_3dgs.ply", "2dgs": "sample_2dgs.ply", "splat": "sample.splat"}

#: Floor: the square |x|, |z| <= FLOOR_HALF_SIZE in the plane y = 0, checkered in cells of
#: FLOOR_CELL (8 across), light and dark grey (display values).
FLOOR_HALF_SIZE = 1.5
FLOOR_CELL = 0.375
FLOOR_COLORS = ((0.85, 0.85, 0.82), (0.22, 0.22, 0.25))
#: Sphere resting on the floor.
SPHERE_CENTRE = (-0.55, 0.5, 0.1)
SPHERE_RADIUS = 0.5
SPHERE_COLOR = (0.80, 0.32, 0.25)
#: Cube resting on the floor (its bottom face left out), turned BOX_YAW about +y, with a solid
#: 3-D checker of BOX_CELL.
BOX_CENTRE = (0.6, 0.3, -0.3)
BOX_HALF_SIZE = 0.3
BOX_YAW = math.radians(30)
BOX_CELL = 0.2
BOX_COLORS = ((0.30, 0.50, 0.82), (0.15, 0.25, 0.55))

#: Mean in-plane standard deviation as a fraction of the sample spacing: neighbours overlap
#: enough for near-opaque cover at the opacities below.
SIGMA_PER_SPACING = 0.6
#: Largest in-plane elongation (ratio of the two scales).
MAX_ELONGATION = 3.0
#: Third (normal) scale of a 3DGS sample, as a fraction of sigma.
FLAT_RATIO = 0.02
#: Samples placed on grids are moved by up to this fraction of the spacing (no moiré).
JITTER = 0.4
#: Degree-1 view dependence, per channel: the colour is SHEEN·C1 brighter seen head-on than
#: edge-on (and as much darker seen from behind); a warm tint.
SHEEN = (0.20, 0.17, 0.12)
#: Opacities: OPAQUE_SHARE of the splats in OPAQUE_RANGE, the rest in TRANSLUCENT_RANGE.
OPAQUE_SHARE = 0.85
OPAQUE_RANGE = (0.9, 0.99)
TRANSLUCENT_RANGE = (0.3, 0.9)


def _grid_patch(rng: np.random.Generator, centre: np.ndarray, u: np.ndarray, v: np.ndarray,
                half_size: float, spacing: float) -> np.ndarray:
    """Jittered grid samples of the square centre + a·u + b·v, |a|, |b| <= half_size."""
    cells = max(1, round(2 * half_size / spacing))
    a, b = np.meshgrid(np.arange(cells) + 0.5, np.arange(cells) + 0.5, indexing="ij")
    ab = np.stack([a.ravel(), b.ravel()], 1)
    ab = (ab + rng.uniform(-JITTER / 2, JITTER / 2, ab.shape)) / cells * 2 * half_size - half_size
    return centre + ab[:, :1] * u + ab[:, 1:] * v


def _checker(points: np.ndarray, cell: float, colors: tuple) -> np.ndarray:
    parity = np.floor(points / cell).astype(np.int64).sum(axis=1) % 2
    return np.asarray(colors, np.float64)[parity]


def _floor(rng: np.random.Generator, spacing: float) -> tuple[np.ndarray, ...]:
    x, z = np.eye(3)[0], np.eye(3)[2]
    position = _grid_patch(rng, np.zeros(3), x, -z, FLOOR_HALF_SIZE, spacing)
    normal = np.tile((0.0, 1.0, 0.0), (len(position), 1))
    return position, normal, _checker(position[:, [0, 2]], FLOOR_CELL, FLOOR_COLORS)


def _sphere(rng: np.random.Generator, spacing: float) -> tuple[np.ndarray, ...]:
    """A Fibonacci lattice (even cover without poles' crowding), turned by a random azimuth."""
    count = round(4 * math.pi * SPHERE_RADIUS**2 / spacing**2)
    i = np.arange(count) + 0.5
    y = 1 - 2 * i / count
    azimuth = i * math.pi * (3 - math.sqrt(5)) + rng.uniform(0, 2 * math.pi)
    ring = np.sqrt(1 - y * y)
    normal = np.stack([ring * np.cos(azimuth), y, ring * np.sin(azimuth)], axis=1)
    color = np.tile(SPHERE_COLOR, (count, 1))
    return np.asarray(SPHERE_CENTRE) + SPHERE_RADIUS * normal, normal, color


def _box(rng: np.random.Generator, spacing: float) -> tuple[np.ndarray, ...]:
    """Five jittered faces in the box's frame (u × v = the outward normal), then turned; the
    bottom one, hidden on the floor, is left out as a capture would have it."""
    positions, normals = [], []
    axes = np.eye(3)
    for a in range(3):
        for sign in (1.0, -1.0):
            if a == 1 and sign < 0:
                continue
            u, v = axes[(a + 1) % 3], axes[(a + 2) % 3]
            if sign < 0:
                u, v = v, u
            face = _grid_patch(rng, sign * BOX_HALF_SIZE * axes[a], u, v, BOX_HALF_SIZE,
                               spacing)
            positions.append(face)
            normals.append(np.tile(sign * axes[a], (len(face), 1)))
    local = np.concatenate(positions)
    color = _checker(local + BOX_HALF_SIZE, BOX_CELL, BOX_COLORS)
    c, s = math.cos(BOX_YAW), math.sin(BOX_YAW)
    yaw = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return local @ yaw.T + BOX_CENTRE, np.concatenate(normals) @ yaw.T, color


def make_sample_capture(seed: int = SAMPLE_SEED, splats: int = SAMPLE_SPLATS) -> Capture:
    """The sample scene as a degree-1 3DGS capture of about ``splats`` flat Gaussians."""
    rng = np.random.default_rng(seed)
    area = (4 * FLOOR_HALF_SIZE**2 + 4 * math.pi * SPHERE_RADIUS**2
            + 5 * (2 * BOX_HALF_SIZE) ** 2)
    spacing = math.sqrt(area / splats)
    parts = [surface(rng, spacing) for surface in (_floor, _sphere, _box)]
    position, normal, base_color = (np.concatenate(p) for p in zip(*parts, strict=True))
    n = len(position)

    t1, t2 = tangent_frame(normal)
    turn = rng.uniform(0, math.pi, n)[:, None]  # the half turn covers every orientation
    u = np.cos(turn) * t1 + np.sin(turn) * t2
    v = np.cross(normal, u)
    rotation = matrix_to_quaternion(np.stack([u, v, normal], axis=2))  # columns: the axes
    sigma = SIGMA_PER_SPACING * spacing
    elongation = np.sqrt(rng.uniform(1, MAX_ELONGATION, n))
    scale = sigma * np.stack([elongation, 1 / elongation, np.full(n, FLAT_RATIO)], axis=1)

    # Colour: C0·sh_0 + 0.5 is the base; sh_1..3 = SHEEN·(n_y, −n_z, n_x) make the degree-1 term
    # −C1·SHEEN·(d·n) for a view direction d: +C1·SHEEN head-on (d = −n), 0 edge-on.
    sh = np.zeros((n, 4, 3))
    sh[:, 0] = display_to_dc(base_color)
    sheen = np.asarray(SHEEN)
    for k, component in ((1, normal[:, 1]), (2, -normal[:, 2]), (3, normal[:, 0])):
        sh[:, k] = component[:, None] * sheen
    opaque = rng.uniform(0, 1, n) < OPAQUE_SHARE
    opacity = np.where(opaque, rng.uniform(*OPAQUE_RANGE, n), rng.uniform(*TRANSLUCENT_RANGE, n))
    return Capture(position, scale, rotation, opacity, sh, "3dgs")


def write_sample_captures(folder: str | Path, seed: int = SAMPLE_SEED,
                          splats: int = SAMPLE_SPLATS) -> dict[str, Path]:
    """Write the sample in each format into ``folder`` (created if need be): the 3DGS PLY, the
    same Gaussians as 2DGS discs (third scale 0) and as a ``.splat`` (degree-0 colour, 8-bit
    colour and rotation). Returns the paths by format."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    capture = make_sample_capture(seed, splats)
    discs = Capture(capture.position, capture.scale * (1, 1, 0), capture.rotation,
                    capture.opacity, capture.sh, "2dgs")
    written = {}
    for format, source in (("3dgs", capture), ("2dgs", discs), ("splat", capture)):
        written[format] = write_capture(folder / SAMPLE_FILES[format], source, format)
    return written


def flat_capture(surfels: Surfels) -> Capture:
    """The surfels as a 3DGS capture of flat Gaussians: each in its surfel's tangent plane with
    the surfel's reconstruction sigma (SIGMA_PER_RADIUS times its radius) along both tangents
    and FLAT_RATIO of it along the normal, its opacity the surfel's alpha, its degree-0 colour
    the display value of the surfel's linear colour (the same surface, to compare the two
    compositing modes)."""
    normal = surfels.normal.astype(np.float64)
    t1, t2 = tangent_frame(surfels.normal)
    sigma = SIGMA_PER_RADIUS * surfels.radius.astype(np.float64)
    sh = display_to_dc(linear_to_srgb(surfels.color.astype(np.float64)))[:, None]
    return Capture(surfels.position, np.stack([sigma, sigma, FLAT_RATIO * sigma], axis=1),
                   matrix_to_quaternion(np.stack([t1, t2, normal], axis=2)), surfels.alpha, sh,
                   "3dgs")
