"""Meshes to surfels. Parsing is trimesh's; sampling is ``trimesh.sample``'s.

A mesh (OBJ with negative indices, materials and textures; PLY with faces; STL; OFF; glTF/GLB)
is loaded with ``trimesh.load`` and turned into surfels in one of two ways:

- ``"area"`` (the default): ``count`` points spread uniformly by area and roughly evenly spaced
  (``trimesh.sample.sample_surface_even``: area-uniform samples thinned by a minimum distance),
  each on a known face. Normal: from the faces (trimesh's vertex normals interpolated where the
  surface is smooth, the face's own normal at creases; see ``_sample_normals``). Colour: the
  texture at the point's UV (the face's UVs interpolated with the point's barycentric
  coordinates from ``trimesh.triangles.points_to_barycentric``, looked up bilinearly by
  ``trimesh.visual.color.uv_to_interpolated_color``), else the vertex colours interpolated the
  same way, else the face colour, else the material colour, else 0.8 grey.
- ``"vertices"``: one surfel per referenced vertex (vertices at one position merged), with
  trimesh's vertex normals (the faces' normals averaged) and the vertex's colour or texel.

Either way the radii come from the local sample spacing (16 nearest neighbours,
``dofsplat.surfels.estimate``) and the area weights from ``dofsplat.surfels.area``. Colours in
files and textures are sRGB-encoded and decoded to linear; their alpha becomes the surfel alpha.
Closed meshes wound inside out are turned right (``trimesh.repair.fix_inversion``).

Loading the files and their checks are in :mod:`dofsplat.io.mesh_files`, the colours of
the samples in :mod:`dofsplat.io.mesh_colours`.
"""

import logging
import math
from pathlib import Path

import numpy as np

from dofsplat.colour import DEFAULT_GREY
from dofsplat.errors import DofsplatError, input_error, warn
from dofsplat.io import MAX_MESH_SAMPLES as MAX_SAMPLES
from dofsplat.io import MESH_SAMPLINGS as SAMPLINGS
from dofsplat.io.mesh_colours import rgba_to_linear, sample_colours, vertex_colours
from dofsplat.io.mesh_files import (
    check_mesh_vertices,
    face_count,
    load_mesh_geometry,
    require_trimesh,
    trimesh,
)
from dofsplat.surfels import Surfels

#: Sampled normals interpolate the vertex normals where a face's corner normals agree within
#: this angle, else they are the face normal (see ``_sample_normals``).
SMOOTH_CORNER_DEGREES = 30.0
#: Radius per estimated spacing of mesh samples. Even area samples leave gaps a little wider
#: than their mean spacing: with radius = spacing, 0.3 % of the bunny's and igea's surface lay
#: outside every disc (specks where a background shows through a sharp surface); at 1.25 it
#: was 2e-5. Such large discs need 24 neighbours in the area weights (with 16 the kernel sum
#: on the bunny had median 1.04, with 24: 1.00, 1st-99th percentiles 0.87-1.30).
RADIUS_SCALE = 1.25
AREA_NEIGHBOURS = 24
#: Surfels sampled from a mesh when no count is given: as many as it has vertices (its own
#: resolution), but at least MIN_DEFAULT_SAMPLES (a low-poly mesh still needs enough discs for
#: its texture and silhouette) and at most MAX_DEFAULT_SAMPLES.
MIN_DEFAULT_SAMPLES = 20_000
MAX_DEFAULT_SAMPLES = 2_000_000


# --- sampling ----------------------------------------------------------------------------------


def default_sample_count(geometry: list) -> int:
    vertices = sum(len(g.vertices) for g in geometry if face_count(g))
    return int(np.clip(vertices, MIN_DEFAULT_SAMPLES, MAX_DEFAULT_SAMPLES))


def _split_count(total: int, weights: np.ndarray) -> np.ndarray:
    """Integer counts summing to ``total``, proportional to ``weights`` (largest remainder)."""
    share = total * weights / weights.sum()
    counts = np.floor(share).astype(np.int64)
    counts[np.argsort(counts - share)[: total - counts.sum()]] += 1
    return counts


def _area_samples(mesh, count: int, seed: int):
    """(points, normals, colour, alpha) of ``count`` even area samples on one mesh."""
    points, face_index = trimesh.sample.sample_surface_even(mesh, count, seed=seed)
    face_index = np.asarray(face_index, np.int64)
    bary = trimesh.triangles.points_to_barycentric(mesh.triangles[face_index], points)
    bary = np.clip(np.nan_to_num(bary, nan=1.0 / 3.0), 0.0, 1.0)
    bary /= np.maximum(bary.sum(axis=1, keepdims=True), 1e-12)
    normals = _sample_normals(mesh, face_index, bary)
    color, alpha = sample_colours(mesh, face_index, bary)
    return np.asarray(points, np.float64), normals, color, alpha


def _merged_vertex_normals(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertex normals per corner (F, 3, 3), face corner index into them).

    trimesh's angle-weighted vertex normals, over vertices merged by position, so that a seam
    where a file splits vertices (UVs, as OBJ loading does) is still smooth."""
    _, inverse = np.unique(np.asarray(mesh.vertices), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    faces = inverse[np.asarray(mesh.faces)]
    normals = trimesh.geometry.weighted_vertex_normals(
        int(inverse.max()) + 1, faces, np.asarray(mesh.face_normals), mesh.face_angles)
    return normals, faces


def _sample_normals(mesh, face_index: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Normals from the faces: trimesh's vertex normals (the faces' normals averaged at each
    vertex) interpolated across the face where its three corner normals agree within
    SMOOTH_CORNER_DEGREES (a smooth surface: smooth shading, and a sliver triangle of a scan
    does not stand out at an odd angle), else the face's own normal (a crease or corner: a
    flat face keeps flat discs)."""
    face_normal = np.asarray(mesh.face_normals)[face_index]
    vertex_normal, faces = _merged_vertex_normals(mesh)
    corners = vertex_normal[faces[face_index]]  # (N, 3, 3)
    cos = math.cos(math.radians(SMOOTH_CORNER_DEGREES))
    agree = np.ones(len(face_index), bool)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        agree &= np.einsum("nc,nc->n", corners[:, i], corners[:, j]) >= cos
    smooth = np.einsum("nk,nkc->nc", bary, corners)
    length = np.linalg.norm(smooth, axis=1)
    agree &= (length > 1e-6) & (np.einsum("nc,nc->n", smooth, face_normal) > 0)
    smooth /= np.where(length > 1e-6, length, 1.0)[:, None]
    return np.where(agree[:, None], smooth, face_normal)


def _vertex_samples(mesh):
    """(points, normals, colour, alpha) at the referenced vertices, one per position."""
    used = np.unique(np.asarray(mesh.faces).reshape(-1))
    _, first = np.unique(np.asarray(mesh.vertices)[used], axis=0, return_index=True)
    index = used[np.sort(first)]
    vertex_normal, faces = _merged_vertex_normals(mesh)
    merged = np.zeros(len(mesh.vertices), np.int64)
    merged[np.asarray(mesh.faces).reshape(-1)] = faces.reshape(-1)
    normals = vertex_normal[merged[index]]
    color, alpha = vertex_colours(mesh, index)
    return np.asarray(mesh.vertices, np.float64)[index], normals, color, alpha


def _prepare(mesh):
    """Drop faces of zero area (no normal), turn a closed mesh wound inside out right."""
    mesh = mesh.copy()
    area = np.asarray(mesh.area_faces)
    if not np.all(area > 0):
        mesh.update_faces(area > 0)
    if len(mesh.faces):
        trimesh.repair.fix_inversion(mesh)
    return mesh


def mesh_points(
    path: Path,
    geometry: list,
    *,
    count: int | None = None,
    sampling: str = "area",
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    """Sample the geometry of a mesh file: (position, normal or None, colour, alpha).

    Meshes are sampled as ``sampling`` says (``count`` in all, split by area; default
    ``default_sample_count``); point clouds in the file add their points (normal None when
    there is no mesh to take normals from; mixing both in one file is refused).
    """
    require_trimesh()
    if sampling not in SAMPLINGS:
        raise DofsplatError(f"{path}: sampling must be one of {', '.join(SAMPLINGS)} "
                            f"(got {sampling!r})")
    for g in geometry:
        check_mesh_vertices(path, g)
    meshes = [_prepare(g) for g in geometry if face_count(g)]
    meshes = [m for m in meshes if len(m.faces)]
    clouds = [g for g in geometry if not face_count(g)]
    if meshes and clouds:
        raise input_error(path, "holds both meshes and point clouds; convert them separately")
    if clouds:
        count = sum(len(c.vertices) for c in clouds)
        warn(f"{path}: no faces: its {count} vertices are read as a point cloud")
        return _cloud_points(clouds)
    if not meshes:
        raise input_error(path, "every face has zero area: nothing to sample")
    if count is None:
        count = default_sample_count(meshes)
    if not 1 <= count <= MAX_SAMPLES:
        raise input_error(path, f"sample count must be in 1..{MAX_SAMPLES} (got {count})")
    parts = []
    if sampling == "vertices":
        parts = [_vertex_samples(m) for m in meshes]
    else:
        counts = _split_count(count, np.array([m.area for m in meshes]))
        # trimesh logs a warning when the thinning leaves fewer points than asked: expected.
        previous = logging.getLogger("trimesh").level
        logging.getLogger("trimesh").setLevel(logging.ERROR)
        try:
            parts = [_area_samples(m, int(c), seed + i)
                     for i, (m, c) in enumerate(zip(meshes, counts, strict=True)) if c > 0]
        finally:
            logging.getLogger("trimesh").setLevel(previous)
    position, normal, color, alpha = (np.concatenate(p) for p in zip(*parts, strict=True))
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.where(length > 0, normal / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])
    return position, normal, color, alpha


def _cloud_points(clouds: list):
    position = np.concatenate([np.asarray(c.vertices, np.float64) for c in clouds])
    colours = []
    for c in clouds:
        rgba = np.asarray(c.colors) if len(getattr(c, "colors", ())) else None
        if rgba is None or len(rgba) != len(c.vertices):
            colours.append((np.full((len(c.vertices), 3), DEFAULT_GREY, np.float32),
                            np.ones(len(c.vertices), np.float32)))
        else:
            colours.append(rgba_to_linear(rgba))
    color = np.concatenate([c for c, _ in colours])
    alpha = np.concatenate([a for _, a in colours])
    return position, None, color, alpha


def read_mesh(
    path: str | Path,
    *,
    count: int | None = None,
    sampling: str = "area",
    seed: int = 0,
    compute_area: bool = True,
) -> Surfels:
    """Surfels sampled from the mesh file at ``path`` (see the module docstring)."""
    from dofsplat.io.pointcloud import surfels_from_points

    path = Path(path)
    geometry = load_mesh_geometry(path)
    position, normal, color, alpha = mesh_points(path, geometry, count=count, sampling=sampling,
                                                 seed=seed)
    return surfels_from_points(path, position, normal, color, alpha, compute_area=compute_area,
                               radius_scale=RADIUS_SCALE, area_neighbours=AREA_NEIGHBOURS)
