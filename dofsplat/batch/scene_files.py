"""A scene and its files as bytes, for Ray workers that cannot read the driver's folder
(``--ship-scene object-store``, :mod:`dofsplat.batch.ray_executor`): the driver collects the
scene file, the model files it names and the files those name in turn (an OBJ's material
library and textures, a glTF's buffers and images, found as trimesh finds them); a worker writes
them to a temporary folder and loads the scene from there."""

import dataclasses
import json
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from dofsplat.errors import DofsplatError
from dofsplat.scene import Scene


@dataclass(frozen=True)
class SceneFiles:
    """A scene file and every file it needs, as bytes, for a worker that cannot read the
    driver's folder. ``files`` maps paths relative to the worker's folder to bytes; ``models``
    maps each ``[[model]]`` index that has a ``file`` to that file's path there. A model's own
    references (an OBJ's material library and textures, a glTF's buffers and images) lie beside
    it as they lie beside the original."""

    source: Path
    scene: bytes
    files: dict[str, bytes]
    models: dict[int, str]

    @property
    def size(self) -> int:
        return len(self.scene) + sum(len(data) for data in self.files.values())


def collect_scene_files(scene_path: Path) -> SceneFiles:
    """Read the scene file at ``scene_path`` and the files its models name (each file once,
    however many models place it)."""
    scene = _read(scene_path, scene_path)
    models = tomllib.loads(scene.decode("utf-8")).get("model", [])
    files: dict[str, bytes] = {}
    folders: dict[Path, str] = {}  # a model file -> its folder among ``files``
    placed: dict[int, str] = {}
    for index, model in enumerate(models if isinstance(models, list) else []):
        if not isinstance(model, dict) or not isinstance(model.get("file"), str):
            continue  # a shape, or a mistake the worker's load reports
        path = (scene_path.parent / model["file"]).resolve()
        if path not in folders:
            folders[path] = folder = f"m{len(folders)}"
            data = _read(path, scene_path)
            files[f"{folder}/{path.name}"] = data
            for side in _side_files(path, data):
                files[f"{folder}/{side.relative_to(path.parent).as_posix()}"] = \
                    _read(side, scene_path)
        placed[index] = f"{folders[path]}/{path.name}"
    return SceneFiles(scene_path, scene, files, placed)


def load_scene_files(shipped: SceneFiles, folder: Path) -> Scene:
    """The scene, loaded from ``shipped`` written out under ``folder`` (which may be deleted
    afterwards: a loaded scene holds its surfels in memory)."""
    from dofsplat.scene.loading import scene_from_dict

    for name, data in shipped.files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    data = tomllib.loads(shipped.scene.decode("utf-8"))
    for index, name in shipped.models.items():
        data["model"][index]["file"] = str(folder / name)
    scene = scene_from_dict(data, folder, str(shipped.source))
    return dataclasses.replace(scene, path=shipped.source)


def _read(path: Path, scene_path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as err:
        raise DofsplatError(f"{scene_path}: cannot read {path} to ship it to the workers "
                            f"(--ship-scene object-store): {err.strerror}") from None


def _side_files(model: Path, data: bytes) -> list[Path]:
    """The files trimesh reads beside a mesh file ``model`` (resolved), found as trimesh finds
    them: an OBJ's first ``mtllib`` and that library's ``map_Kd`` textures; a glTF's buffer
    and image URIs that are not embedded data. Names that trimesh would not find are left
    out (the worker's load then goes as it would here)."""
    suffix = model.suffix.lower()
    if suffix == ".obj":
        text = data.decode("utf-8", "replace")
        at = text.find("mtllib")
        libraries = _beside(model, [text[at + 6:].split("\n", 1)[0]]) if at >= 0 else []
        if not libraries:
            return []
        lines = libraries[0].read_text("utf-8", "replace").splitlines()
        names = [line[line.lower().index("map_kd") + 6:] for line in lines
                 if line.lower().split()[:1] == ["map_kd"]]
        return [*libraries, *_beside(model, names)]
    if suffix == ".gltf":
        try:
            tree = json.loads(data)
            uris = [item["uri"] for key in ("buffers", "images") for item in tree.get(key, [])
                    if isinstance(item, dict) and isinstance(item.get("uri"), str)]
        except (ValueError, AttributeError, TypeError):
            return []  # not a glTF's JSON: the worker's trimesh says so
        return _beside(model, [uri for uri in uris if "base64," not in uri])
    return []


def _beside(model: Path, names: list[str]) -> list[Path]:
    """The files ``names`` as trimesh's FilePathResolver finds them for ``model``: as given,
    without a leading '/', or by the base name, and only inside the model's folder."""
    found = []
    for name in (name.strip() for name in names):
        for candidate in (name, name.lstrip("/"), os.path.basename(name)):
            path = (model.parent / candidate).resolve()
            if candidate and path.is_relative_to(model.parent) and path.is_file():
                found.append(path)
                break
    return found
