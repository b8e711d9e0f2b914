"""The scenes the benchmarks measure, at a benchmark's resolution: the default scene, the
default layout made denser to any surfel count, a scene file, and a real scan (vertices only).
"""

import copy
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dofsplat.bench.common import timed
from dofsplat.errors import DofsplatError
from dofsplat.scene import Light, Model, RenderSettings, Scene
from dofsplat.scene.camera import Camera, Lens
from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene, scene_from_dict
from dofsplat.scene.overrides import apply_overrides
from dofsplat.shared import not_found_note, shared_model
from dofsplat.surfels import Surfels
from dofsplat.surfels.area import area_weights
from dofsplat.surfels.estimate import estimate_normals, estimate_radii

#: The real scan used by default, from the shared models (see dofsplat.shared).
DEFAULT_SCAN_NAME = "igea.ply"
#: Colour of the scan (it has none), linear RGB: a plaster white.
SCAN_COLOR = (0.78, 0.74, 0.68)
#: The scan is seen from this direction (its face looks along +z, y up), framed to fit.
SCAN_VIEW_DIRECTION = (0.35, 0.25, 1.0)
SCAN_FOV_Y = 40.0


@dataclass
class BenchScene:
    """One benchmarked scene at the benchmark's resolution, with what it took to make."""

    name: str
    scene: Scene
    description: str
    setup_s: float
    psnr: bool = False  # bench lod: score LOD and no-LOD against accum on this scene
    time_hierarchy: bool = False  # bench lod: time build_hierarchy and the warm-cache reload
    info: dict[str, Any] = field(default_factory=dict)


def default_scene(width: int, height: int) -> BenchScene:
    """``scenes/default.toml`` at the benchmark resolution."""
    scene, ms = timed(lambda: load_scene(DEFAULT_SCENE_PATH))
    return BenchScene("default", apply_overrides(scene, width=width, height=height),
                      f"{DEFAULT_SCENE_PATH.name}", ms / 1e3, psnr=True)


def dense_scene(min_surfels: int, width: int, height: int,
                default_surfels: int | None = None) -> BenchScene:
    """The default scene's layout with every shape's ``spacing`` scaled by one factor, about the
    largest that gives at least ``min_surfels`` surfels (denser or sparser than the default).
    ``default_surfels``: the default scene's count, where already known."""
    start = time.perf_counter()
    data = tomllib.loads(DEFAULT_SCENE_PATH.read_text())
    base = default_surfels or load_scene(DEFAULT_SCENE_PATH).surfel_count
    # Counts go about as 1 / spacing^2 (a factor > 1 makes it sparser); aim 2 % past the target,
    # since the grids' rounding makes the first guess fall short about as often as not.
    factor = 0.98 * math.sqrt(base / min_surfels)
    for _ in range(20):
        scaled = copy.deepcopy(data)
        for model in scaled.get("model", []):
            if "spacing" in model:
                model["spacing"] *= factor
        scene = scene_from_dict(scaled, DEFAULT_SCENE_PATH.parent, f"dense {DEFAULT_SCENE_PATH}")
        if scene.surfel_count >= min_surfels:
            break
        factor *= 0.98
    else:
        raise DofsplatError(f"cannot reach {min_surfels} surfels by shrinking the spacings of "
                            f"{DEFAULT_SCENE_PATH}")
    setup_s = time.perf_counter() - start
    return BenchScene("dense", apply_overrides(scene, width=width, height=height),
                      f"{DEFAULT_SCENE_PATH.name}, every spacing x {factor:.3f}", setup_s,
                      time_hierarchy=True, info={"spacing_factor": factor})


def read_scan_surfels(path: Path) -> tuple[Surfels, dict[str, Any]]:
    """The vertices of a PLY scan (other elements, e.g. ``tristrips``, ignored) as surfels:
    PCA normals oriented over the k-NN graph, k-NN radii, partition-of-unity area weights.
    Rows with a non-finite coordinate are dropped (and counted)."""
    from plyfile import PlyData

    try:
        vertex = PlyData.read(str(path))["vertex"]
        position = np.stack([vertex[c] for c in ("x", "y", "z")], axis=1).astype(np.float64)
    except (OSError, KeyError, ValueError) as err:
        raise DofsplatError(f"{path}: cannot read the scan's x y z vertices ({err})") from None
    finite = np.isfinite(position).all(axis=1)
    position = position[finite]
    if len(position) < 3:
        raise DofsplatError(f"{path}: fewer than 3 finite vertices")
    timings: dict[str, Any] = {"vertices": len(position), "dropped_rows": int((~finite).sum())}
    normal, timings["normals_ms"] = timed(lambda: estimate_normals(position))
    radius, timings["radii_ms"] = timed(lambda: estimate_radii(position))
    area, timings["area_weights_ms"] = timed(lambda: area_weights(position, normal, radius))
    color = np.broadcast_to(np.asarray(SCAN_COLOR, np.float32), position.shape)
    return Surfels(position, normal, radius, color, None, area), timings


def scan_scene(path: Path, width: int, height: int) -> BenchScene:
    """A scan, framed from ``SCAN_VIEW_DIRECTION`` to fit the view, focused on its centre,
    lit by one directional light."""
    (surfels, info), ms = timed(lambda: read_scan_surfels(path))
    centre = 0.5 * (surfels.position.min(axis=0) + surfels.position.max(axis=0))
    bound = float(np.linalg.norm(surfels.position - centre, axis=1).max())
    distance = bound / math.sin(math.radians(SCAN_FOV_Y) / 2.0)  # the bounding sphere fits
    direction = np.asarray(SCAN_VIEW_DIRECTION) / np.linalg.norm(SCAN_VIEW_DIRECTION)
    camera = Camera(position=tuple(centre + distance * direction), look_at=tuple(centre),
                    fov_y=SCAN_FOV_Y, width=width, height=height, near=0.05 * distance,
                    far=10.0 * distance)
    scene = Scene(
        camera=camera,
        lens=Lens(focus_distance=distance),
        render=RenderSettings(shading="phong", background=(0.55, 0.65, 0.8), ambient=0.25),
        lights=[Light(direction=(-0.4, -1.0, -0.6), color=(1.0, 0.97, 0.9), intensity=0.9)],
        models=[Model(name=path.stem, surfels=surfels, specular=0.2)],
        path=path,
    )
    return BenchScene(path.stem, scene, f"{path.name}: vertices only, normals, radii and area "
                      "weights estimated", ms / 1e3, info=info)


def default_scan() -> Path | None:
    """The shared models' igea.ply, or None where no shared folder is found."""
    return shared_model(DEFAULT_SCAN_NAME)


def scan_scene_or_note(scan: Path | None, width: int, height: int,
                       notes: list[str]) -> BenchScene | None:
    """:func:`scan_scene` of ``scan``; where it is missing (None: no shared folder was found),
    None and a note saying where it was looked for."""
    if scan is not None and scan.is_file():
        return scan_scene(scan, width, height)
    notes.append(f"scan scene skipped: {scan} not found" if scan is not None
                 else f"scan scene skipped: {not_found_note()}")
    return None


def file_scene(path: Path, width: int, height: int) -> BenchScene:
    """A scene file (its own lens and settings) at the benchmark resolution."""
    scene, ms = timed(lambda: load_scene(path))
    return BenchScene(path.stem, apply_overrides(scene, width=width, height=height), path.name,
                      ms / 1e3)
