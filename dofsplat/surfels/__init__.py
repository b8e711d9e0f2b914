"""Surfels: oriented discs sampling a surface, the renderer's input primitive.

Made by ``ply`` (surfel PLY files) and ``shapes`` (procedural plane, sphere, box; other model
files are turned into surfels by :mod:`dofsplat.io`); ``estimate`` and ``area`` give the
normals, radii and area weights a source lacks.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


@dataclass
class Surfels:
    """A set of N surfels in one coordinate frame (model or world).

    ``radius`` is the disc radius at which the discs cover the surface without holes; the
    reconstruction Gaussian has sigma = SIGMA_PER_RADIUS * radius. ``area`` is the area weight A_k
    (scene units^2) that makes the kernels a partition of unity on the surface (DESIGN §3).
    Colours are linear RGB in [0, 1]; ``alpha`` is the per-surfel opacity.
    """

    position: np.ndarray  # (N, 3) float64
    normal: np.ndarray  # (N, 3) float32, unit length
    radius: np.ndarray  # (N,) float32, > 0
    color: np.ndarray  # (N, 3) float32, linear
    alpha: np.ndarray = field(default=None)  # (N,) float32 in [0, 1]; None -> opaque
    area: np.ndarray = field(default=None)  # (N,) float32; None -> not computed yet

    def __post_init__(self) -> None:
        self.position = np.ascontiguousarray(self.position, dtype=np.float64).reshape(-1, 3)
        n = len(self.position)
        self.normal = np.ascontiguousarray(self.normal, dtype=np.float32).reshape(n, 3)
        self.radius = np.ascontiguousarray(self.radius, dtype=np.float32).reshape(n)
        self.color = np.ascontiguousarray(self.color, dtype=np.float32).reshape(n, 3)
        if self.alpha is None:
            self.alpha = np.ones(n, np.float32)
        self.alpha = np.ascontiguousarray(self.alpha, dtype=np.float32).reshape(n)
        if self.area is not None:
            self.area = np.ascontiguousarray(self.area, dtype=np.float32).reshape(n)

    def __len__(self) -> int:
        return len(self.position)

    @cached_property
    def plane_deviation(self) -> np.ndarray:
        """(N,) float32 :func:`dofsplat.surfels.area.plane_deviation` of these surfels, found
        once (a k-NN query) for both the records without LOD and a hierarchy's level 0."""
        from dofsplat.surfels.area import plane_deviation  # scipy, only when it is asked for

        return plane_deviation(self.position, self.normal)

    def subset(self, index: np.ndarray) -> "Surfels":
        return Surfels(
            self.position[index],
            self.normal[index],
            self.radius[index],
            self.color[index],
            self.alpha[index],
            None if self.area is None else self.area[index],
        )

    @staticmethod
    def concatenate(parts: "list[Surfels]") -> "Surfels":
        if not parts:
            return Surfels(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
        areas = [p.area for p in parts]
        return Surfels(
            np.concatenate([p.position for p in parts]),
            np.concatenate([p.normal for p in parts]),
            np.concatenate([p.radius for p in parts]),
            np.concatenate([p.color for p in parts]),
            np.concatenate([p.alpha for p in parts]),
            None if any(a is None for a in areas) else np.concatenate(areas),
        )


def tangent_frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (t1, t2) per normal with t1 x t2 = n (vectorised, no singularity:
    the helper axis is the one least aligned with n)."""
    n = np.asarray(normal, np.float64)
    helper = np.zeros_like(n)
    helper[np.arange(len(n)), np.argmin(np.abs(n), axis=1)] = 1.0
    t1 = np.cross(helper, n)
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    t2 = np.cross(n, t1)
    return t1, t2
