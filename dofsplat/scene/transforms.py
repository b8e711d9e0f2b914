"""Model space to world space: a model's ``translate``, ``rotate_deg`` and ``scale`` keys."""

import numpy as np

from dofsplat.surfels import Surfels


def rotation_matrix(rotate_deg: tuple[float, float, float]) -> np.ndarray:
    """R = Rz @ Ry @ Rx: XYZ Euler angles in degrees, applied about x first, then y, then z."""
    ax, ay, az = np.radians(rotate_deg)
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def transform_surfels(
    surfels: Surfels,
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    scale: float = 1.0,
) -> Surfels:
    """Model -> world: p' = R (s p) + t. Normals rotate; radii scale by s, area weights by s^2
    (a uniform scale keeps the partition of unity, so the weights need no recomputation)."""
    r = rotation_matrix(rotate_deg)
    position = (surfels.position * scale) @ r.T + np.asarray(translate, np.float64)
    normal = surfels.normal.astype(np.float64) @ r.T
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    area = None if surfels.area is None else surfels.area * np.float32(scale * scale)
    return Surfels(position, normal, surfels.radius * np.float32(scale), surfels.color.copy(),
                   surfels.alpha.copy(), area)
