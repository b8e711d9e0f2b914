"""Model import: meshes and point clouds in the formats users have, turned into surfels.

:func:`read_model` picks the reader by the file's extension (and, for PLY, by its content):

- ``.ply``: a ``face`` or ``tristrips`` element makes it a mesh (:mod:`dofsplat.io.mesh`); a
  ``vertex`` element with capture properties (3DGS, 2DGS) a Gaussian-splat capture; otherwise
  it is a point set for the surfel reader (:mod:`dofsplat.surfels.ply`, plyfile);
- ``.splat``: a Gaussian-splat capture (antimatter15 records);
- ``.pcd``: a point cloud (:mod:`dofsplat.io.pointcloud`, pypcd4);
- ``.pts``: an Expe binary point set (position, radius, normal, colour records);
- ``.obj .stl .off .glb .gltf``: a mesh (trimesh).

Captures are not surfels: :func:`model_kind` says "capture" and
:func:`dofsplat.captures.files.read_capture` reads them (a scene's ``[[model]]`` does so).
Used by ``dofsplat convert`` and by a scene's ``[[model]] file = ...``. Meshes and PCD need the
``io`` extra (trimesh, pypcd4, Pillow); surfel PLY files do not.
"""

import os
from collections import OrderedDict
from pathlib import Path

from dofsplat.errors import input_error
from dofsplat.surfels import Surfels

MESH_SUFFIXES = (".obj", ".stl", ".off", ".glb", ".gltf")
POINT_CLOUD_SUFFIXES = (".pcd", ".pts")
PLY_SUFFIX = ".ply"
CAPTURE_SUFFIX = ".splat"
SUFFIXES = (PLY_SUFFIX, CAPTURE_SUFFIX, *POINT_CLOUD_SUFFIXES, *MESH_SUFFIXES)
#: How surfels are placed on a mesh ("area": even area-uniform samples; "vertices": one per
#: vertex); the scene key ``mesh_sampling``.
MESH_SAMPLINGS = ("area", "vertices")
#: Largest surfel count asked of a mesh (a typo must not exhaust the memory).
MAX_MESH_SAMPLES = 20_000_000
#: Models kept in memory (a scene that places one file several times reads it once).
_CACHE_SIZE = 8
_cache: "OrderedDict[tuple, Surfels]" = OrderedDict()


def model_kind(path: str | os.PathLike) -> str:
    """"mesh", "points" (PCD), "surfels" (a PLY point set) or "capture" (a 3DGS/2DGS PLY or
    a ``.splat``) for a model file; a one-line DofsplatError for an extension no reader
    takes."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        return "mesh"
    if suffix in POINT_CLOUD_SUFFIXES:
        return "points"
    if suffix == CAPTURE_SUFFIX:
        return "capture"
    if suffix == PLY_SUFFIX:
        from dofsplat.captures.files import is_capture_ply

        if is_capture_ply(path):
            return "capture"
        return "mesh" if _ply_is_mesh(path) else "surfels"
    raise input_error(path, f"unknown model file extension '{path.suffix}' "
                      f"(known: {' '.join(SUFFIXES)})")


def _ply_is_mesh(path: Path) -> bool:
    from dofsplat.surfels.ply import MESH_ELEMENTS, read_ply, read_ply_header

    # The header alone says it; a file without a readable header gets plyfile's one-line error.
    elements = read_ply_header(path)
    names = elements if elements is not None else [el.name for el in read_ply(path).elements]
    return any(name in MESH_ELEMENTS for name in names)


def read_model(
    path: str | os.PathLike,
    *,
    samples: int | None = None,
    sampling: str | None = None,
    seed: int = 0,
    compute_area: bool = True,
) -> Surfels:
    """Surfels from a model file of any supported kind (see the module docstring).

    ``samples`` (surfel count; default: the mesh's vertex count, at least 20000) and
    ``sampling`` ("area": even area samples, the default; "vertices": one per vertex) apply
    to meshes only; giving them for a point set is an error. The result is a fresh copy: the
    caller may change it. Files are cached by path, size and modification time.
    """
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such file" if not path.exists() else "not a file")
    kind = model_kind(path)
    if kind == "capture":
        raise input_error(path, "is a Gaussian-splat capture, not surfels (read it with "
                          "dofsplat.captures.files.read_capture)")
    if kind != "mesh":
        given = [name for name, v in (("samples", samples), ("sampling", sampling)) if v]
        if given:
            raise input_error(path, f"'{given[0]}' applies to meshes only; this file is a "
                              "point set")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns, kind, samples, sampling, seed,
           compute_area)
    if key in _cache:
        _cache.move_to_end(key)
        return _copy(_cache[key])
    if kind == "mesh":
        from dofsplat.io.mesh import read_mesh

        surfels = read_mesh(path, count=samples, sampling=sampling or "area", seed=seed,
                            compute_area=compute_area)
    elif kind == "points":
        from dofsplat.io.pointcloud import read_expe_pts, read_pcd

        reader = read_expe_pts if path.suffix.lower() == ".pts" else read_pcd
        surfels = reader(path, compute_area=compute_area)
    else:
        from dofsplat.surfels.ply import read_surfel_ply

        surfels = read_surfel_ply(path, compute_area=compute_area)
        if len(surfels) == 0:
            raise input_error(path, "no points (an empty vertex element): nothing to render")
    _cache[key] = surfels
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return _copy(surfels)


def _copy(s: Surfels) -> Surfels:
    return Surfels(s.position.copy(), s.normal.copy(), s.radius.copy(), s.color.copy(),
                   s.alpha.copy(), None if s.area is None else s.area.copy())


__all__ = ["SUFFIXES", "model_kind", "read_model"]
