"""Files opened in a running viewer (dropped on its window): a scene TOML, a batch spec (its
first keyframe shown), or a model file (surfel PLY, point cloud, mesh, Gaussian-splat capture:
whatever a scene's ``[[model]] file`` takes) viewed on its own with a camera framed on it.
Every failure is a one-line DofsplatError; the viewer shows it and keeps the scene it had."""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dofsplat.errors import DofsplatError
from dofsplat.scene import Scene
from dofsplat.scene.camera import Camera, Lens
from dofsplat.scene.loading import load_scene, scene_from_dict
from dofsplat.viewer.keyframes import is_batch_spec, load_keyframes

#: A framed model fills this fraction of the image's height.
FRAME_FILL = 0.8
#: A framed model's far side gets this CoC radius (px): a depth of field that shows.
FRAMED_BACK_COC_PX = 6.0


@dataclass
class Opened:
    """What a file opened as: the scene to show, the file its models come from, and the
    keyframes of a batch spec (empty otherwise)."""

    scene: Scene
    source: Path
    keyframes: list[Scene] = field(default_factory=list)


def open_file(path: str | Path, current: Scene) -> Opened:
    """Open ``path``; a model file keeps ``current``'s image size, lights and render
    settings."""
    path = Path(path)
    if not path.is_file():
        raise DofsplatError(f"{path}: {'no such file' if not path.exists() else 'not a file'}")
    if path.suffix.lower() == ".toml":
        if is_batch_spec(path):
            source, keyframes = load_keyframes(path)
            return Opened(keyframes[0], source, keyframes)
        return Opened(load_scene(path), path)
    loaded = scene_from_dict({"model": [{"file": path.name}]}, path.parent, str(path))
    if loaded.surfel_count == 0:
        raise DofsplatError(f"{path}: the model has no surfels or Gaussians to show")
    # The compositing follows the new model's kind (a capture: "alpha"), not the old scene's.
    render = dataclasses.replace(current.render, compositing=loaded.render.compositing)
    scene = dataclasses.replace(current, models=loaded.models, lights=list(current.lights),
                                render=render, path=None)
    scene.compositing()  # a one-line error now rather than at the first frame
    camera = framed_camera(scene, current.camera)
    return Opened(dataclasses.replace(scene, camera=camera,
                                      lens=framed_lens(scene, camera, current.lens)), path)


def _sphere(scene: Scene) -> tuple[np.ndarray, float]:
    lo, hi = scene.bounds()
    return (lo + hi) / 2.0, max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)


def framed_camera(scene: Scene, camera: Camera) -> Camera:
    """``camera``'s size, field of view and up, looking at the centre of the scene's bounds
    from the front (+z) and a little above, at the distance where their bounding sphere fills
    :data:`FRAME_FILL` of the image height."""
    centre, radius = _sphere(scene)
    half_fov = math.radians(camera.fov_y) / 2.0
    distance = radius / math.sin(half_fov * FRAME_FILL)
    direction = np.array([0.0, 0.35, 1.0]) / math.hypot(0.35, 1.0)
    position = centre + distance * direction
    return dataclasses.replace(camera, position=tuple(float(v) for v in position),
                               look_at=tuple(float(v) for v in centre), up=(0.0, 1.0, 0.0),
                               near=max(distance - 2.0 * radius, 1e-3 * distance),
                               far=distance + 4.0 * radius)


def framed_lens(scene: Scene, camera: Camera, lens: Lens) -> Lens:
    """Focused on the centre, with the aperture that blurs the far side of the bounding sphere
    by :data:`FRAMED_BACK_COC_PX`."""
    centre, radius = _sphere(scene)
    distance = float(np.linalg.norm(np.subtract(camera.position, centre)))
    spread = 1.0 / distance - 1.0 / (distance + radius)
    return dataclasses.replace(lens, focus_distance=distance,
                               aperture_radius=FRAMED_BACK_COC_PX / (camera.eta * spread))
