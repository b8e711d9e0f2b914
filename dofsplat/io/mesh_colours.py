"""The colours of mesh samples: a texture at the sample's UV, else vertex colours interpolated
at its barycentric coordinates, else the face's, else the material's, else grey. Colours in files
and textures are sRGB-encoded 8-bit and decoded to linear; their alpha becomes the surfel
alpha."""

import numpy as np

from dofsplat.colour import DEFAULT_GREY, srgb_to_linear
from dofsplat.io.mesh_files import trimesh


def rgba_to_linear(rgba: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """uint8 sRGB RGBA (N, 3 or 4) -> (linear RGB float32, alpha float32)."""
    rgba = np.asarray(rgba, np.float64)
    color = srgb_to_linear(np.clip(rgba[:, :3] / 255.0, 0.0, 1.0)).astype(np.float32)
    alpha = rgba[:, 3] / 255.0 if rgba.shape[1] > 3 else np.ones(len(rgba))
    return color, np.clip(alpha, 0.0, 1.0).astype(np.float32)


def _texture(mesh):
    """(uv, image) of a textured mesh, or None."""
    visual = mesh.visual
    if getattr(visual, "kind", None) != "texture":
        return None
    uv = getattr(visual, "uv", None)
    image = getattr(getattr(visual, "material", None), "image", None)
    if uv is None or image is None or len(uv) != len(mesh.vertices):
        return None
    return np.asarray(uv, np.float64), image


def _material_rgba(mesh) -> np.ndarray | None:
    material = getattr(mesh.visual, "material", None)
    color = getattr(material, "main_color", None)
    return None if color is None else np.asarray(color, np.float64).reshape(1, -1)


def sample_colours(mesh, face_index: np.ndarray, bary: np.ndarray):
    """Linear colour and alpha at points given by face index and barycentric coordinates."""
    n = len(face_index)
    corners = np.asarray(mesh.faces)[face_index]  # (N, 3) vertex indices
    texture = _texture(mesh)
    kind = getattr(mesh.visual, "kind", None)
    if texture is not None:
        uv, image = texture
        uv_points = np.einsum("nk,nkc->nc", bary, uv[corners])
        return rgba_to_linear(trimesh.visual.color.uv_to_interpolated_color(uv_points, image))
    if kind == "vertex":
        color, alpha = rgba_to_linear(mesh.visual.vertex_colors)
        # Interpolate in linear light (the decoded corner colours), as the renderer blends.
        return (np.einsum("nk,nkc->nc", bary, color[corners]).astype(np.float32),
                np.einsum("nk,nk->n", bary, alpha[corners]).astype(np.float32))
    if kind == "face":
        return rgba_to_linear(np.asarray(mesh.visual.face_colors)[face_index])
    material = _material_rgba(mesh) if kind == "texture" else None
    if material is not None:
        color, alpha = rgba_to_linear(material)
        return np.repeat(color, n, axis=0), np.repeat(alpha, n)
    return np.full((n, 3), DEFAULT_GREY, np.float32), np.ones(n, np.float32)


def vertex_colours(mesh, vertex_index: np.ndarray):
    texture = _texture(mesh)
    kind = getattr(mesh.visual, "kind", None)
    if texture is not None:
        uv, image = texture
        rgba = trimesh.visual.color.uv_to_interpolated_color(uv[vertex_index], image)
        return rgba_to_linear(rgba)
    if kind in ("vertex", "face"):  # trimesh turns face colours into vertex colours
        return rgba_to_linear(np.asarray(mesh.visual.vertex_colors)[vertex_index])
    n = len(vertex_index)
    material = _material_rgba(mesh) if kind == "texture" else None
    if material is not None:
        color, alpha = rgba_to_linear(material)
        return np.repeat(color, n, axis=0), np.repeat(alpha, n)
    return np.full((n, 3), DEFAULT_GREY, np.float32), np.ones(n, np.float32)
