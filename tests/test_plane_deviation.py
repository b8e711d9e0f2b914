"""Plane deviation (surfels.area.plane_deviation): how far a surfel's neighbours lie off its
tangent plane, and its bound on a LOD node's surfels (lod._node_deviation)."""

import numpy as np

from dofsplat import lod
from dofsplat.splats import hierarchy_splats, surfel_splats
from dofsplat.surfels.area import plane_deviation
from dofsplat.surfels.shapes import plane, sphere


def test_a_jittered_plane_has_none_and_a_sphere_its_sag():
    flat = plane(size=(1.0, 1.0), spacing=0.02)
    assert np.max(flat.plane_deviation) < 1e-6
    radius = 0.5
    ball = sphere(radius=radius, spacing=0.02)
    delta = plane_deviation(ball.position, ball.normal)
    # A neighbour at distance d lies d^2 / (2R) off the tangent plane; the 16 nearest are within
    # a few spacings.
    assert (delta > 0).all()
    assert np.median(delta) < (4 * 0.02) ** 2 / (2 * radius)
    assert np.median(delta) > 0.02**2 / (2 * radius)


def test_records_carry_it_and_nodes_bound_their_children():
    ball = sphere(radius=0.5, spacing=0.03)
    rows = surfel_splats(ball, np.zeros(3))
    np.testing.assert_allclose(rows["deviation"][:, 0], ball.plane_deviation)
    h = lod.build_hierarchy(ball)
    assert h.levels >= 2
    np.testing.assert_allclose(h.deviation[: h.level_offsets[1]], ball.plane_deviation)
    child = np.flatnonzero(h.parent >= 0)
    assert (h.deviation[h.parent[child]] >= h.deviation[child]).all()
    normal = np.cross(h.axis_u, h.axis_v)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    off = np.abs(np.einsum("ij,ij->i", h.position[child] - h.position[h.parent[child]],
                           normal[h.parent[child]]))
    assert (h.deviation[h.parent[child]] >= h.deviation[child] + off - 1e-9).all()
    np.testing.assert_allclose(hierarchy_splats(h, np.zeros(3))["deviation"][:, 0],
                               h.deviation, rtol=1e-6)
