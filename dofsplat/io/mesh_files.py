"""Mesh files loaded with trimesh (``trimesh.load``): every geometry of the file in its world
frame, each failure a one-line error naming the file, and the vertex check before sampling.

PLY files: trimesh reads ``face`` elements. A PLY whose connectivity is a ``tristrips`` element
(strips of vertex indices, -1 restarting a strip; igea.ply is one) comes out of trimesh as a bare
point cloud, so only then the strips are read with plyfile and decoded here into triangles
(alternate triangles flipped so the winding stays consistent, degenerate ones dropped).
"""

from pathlib import Path

import numpy as np

from dofsplat.errors import DofsplatError, input_error
from dofsplat.surfels.ply import read_ply

try:  # the optional "io" extra, with the submodules mesh.py and mesh_colours.py use
    import trimesh
    import trimesh.geometry
    import trimesh.repair
    import trimesh.sample
    import trimesh.triangles
    import trimesh.visual.color
except ImportError:  # pragma: no cover - exercised only without the extra
    trimesh = None


def require_trimesh() -> None:
    if trimesh is None:
        raise DofsplatError(
            "mesh import needs trimesh, Pillow and pypcd4: pip install 'dofsplat[io]'"
        )


def load_mesh_geometry(path: Path) -> list:
    """The geometries in a mesh file: a list of ``trimesh.Trimesh`` (in the file's world frame,
    scene-graph transforms applied) and ``trimesh.PointCloud``. Every failure is a one-line
    DofsplatError naming the file."""
    require_trimesh()
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such file" if not path.exists() else "not a file")
    try:
        # process=False: no silent vertex merging or NaN removal; bad data is reported below.
        loaded = trimesh.load(str(path), process=False)
    except Exception as err:  # trimesh raises whatever its parsers meet
        kind = path.suffix.lstrip(".").upper() or "mesh"
        cause = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise input_error(path, f"not a readable {kind} file ({type(err).__name__}: {cause})")\
            from err
    if isinstance(loaded, trimesh.Scene):
        geometry = loaded.dump(concatenate=False) if loaded.geometry else []
    else:
        geometry = [loaded]
    geometry = [g for g in geometry if isinstance(g, trimesh.Trimesh | trimesh.PointCloud)]
    geometry = [g for g in geometry if len(g.vertices)]
    if path.suffix.lower() == ".ply" and not any(face_count(g) for g in geometry):
        strips = _tristrip_mesh(path)
        if strips is not None:
            geometry = [strips]
    if not geometry:
        raise input_error(path, "no faces or points found (empty, or not a mesh file)")
    return geometry


def face_count(geometry) -> int:
    return len(getattr(geometry, "faces", ()))


def _tristrip_mesh(path: Path):
    """A Trimesh from a PLY's ``vertex`` and ``tristrips`` elements, or None without strips."""
    ply = read_ply(path)  # plyfile, memory-mapped; a one-line error for unreadable files
    names = [el.name for el in ply.elements]
    if "tristrips" not in names or "vertex" not in names:
        return None
    vertex = ply["vertex"].data
    missing = [a for a in "xyz" if vertex.dtype.names is None or a not in vertex.dtype.names]
    if missing:
        raise input_error(path, "missing in the vertex element", field=missing[0])
    vertices = np.stack([np.asarray(vertex[a], np.float64) for a in "xyz"], axis=1)
    strips = ply["tristrips"].data
    prop = strips.dtype.names[0] if strips.dtype.names else None
    if prop is None or strips.dtype[prop].kind != "O":
        raise input_error(path, "must be a list property", field="tristrips")
    faces = decode_tristrips(path, [np.asarray(s) for s in strips[prop]], len(vertices))
    colors = None
    if vertex.dtype.names and all(c in vertex.dtype.names for c in ("red", "green", "blue")):
        channels = [vertex[c] for c in ("red", "green", "blue", "alpha") if c in vertex.dtype.names]
        colors = np.stack(channels, axis=1)
        if colors.dtype.kind == "f":
            colors = np.round(np.clip(colors, 0, 1) * 255)
        colors = colors.astype(np.uint8)
    return trimesh.Trimesh(vertices, faces, vertex_colors=colors, process=False)


def decode_tristrips(path: Path, strips: list[np.ndarray], n_vertices: int) -> np.ndarray:
    """(F, 3) triangles from triangle strips (each a vertex index list, -1 restarting a strip).

    Triangle i of a strip is (v_i, v_i+1, v_i+2), with the first two swapped for odd i so all
    keep the winding of the first; triangles with a repeated vertex (the strips' joins) are
    dropped. Indices outside [-1, n_vertices) are an error naming the strip row and field.
    """
    pieces = []
    for row, strip in enumerate(strips):
        s = np.asarray(strip).astype(np.int64).reshape(-1)
        bad = np.flatnonzero((s < -1) | (s >= n_vertices))
        if len(bad):
            raise input_error(path, f"vertex index {s[bad[0]]} out of range (the file has "
                              f"{n_vertices} vertices)", row=row, field="tristrips")
        pieces += [s, np.array([-1])]
    if not pieces:
        return np.zeros((0, 3), np.int64)
    flat = np.concatenate(pieces)
    i = np.arange(len(flat))
    # Index of each entry within its strip: distance to the last -1 before it.
    start = np.maximum.accumulate(np.where(flat == -1, i, -1)) + 1
    a, b, c = flat[:-2], flat[1:-1], flat[2:]
    odd = ((i[:-2] - start[:-2]) % 2).astype(bool)
    tri = np.stack([np.where(odd, b, a), np.where(odd, a, b), c], axis=1)
    keep = (tri >= 0).all(axis=1) & (a != b) & (b != c) & (a != c)
    return tri[keep]


def check_mesh_vertices(path: Path, mesh) -> None:
    """Finite vertices (the ones faces use), else an error naming the vertex row and field."""
    vertices = np.asarray(mesh.vertices, np.float64)
    used = np.zeros(len(vertices), bool)
    if face_count(mesh):
        used[np.asarray(mesh.faces).reshape(-1)] = True
    else:
        used[:] = True
    bad = ~np.isfinite(vertices) & used[:, None]
    if bad.any():
        row, axis = np.argwhere(bad)[0]
        raise input_error(path, "vertex coordinate is not a finite number (NaN or Inf)",
                          row=int(row), field="xyz"[axis])
