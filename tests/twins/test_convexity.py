"""Convexity of collision meshes against their hulls, and overlaps with the real shape."""

from __future__ import annotations

import pytest
import trimesh

from funart.twins.convexity import SolidQuery, convexity, overlap_depth
from twin_helpers import box_mesh, carcass_boxes


def test_convex_shapes():
    for mesh in (trimesh.creation.box(extents=(0.4, 0.3, 0.2)), trimesh.creation.cylinder(0.05, 0.3, sections=48), trimesh.creation.icosphere(3, 0.1)):
        c = convexity(mesh, 0.008)
        assert not c.nonconvex and c.concavity_m < 1e-6 and c.empty_fraction == pytest.approx(0.0, abs=1e-6)


def test_hollow_and_open_shapes():
    outer, inner = box_mesh((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)), box_mesh((-0.4, -0.4, -0.4), (0.4, 0.4, 0.4))
    hollow = trimesh.boolean.difference([outer, inner], engine="manifold")
    c = convexity(hollow, 0.008)  # an enclosed void: its outer surface is its hull's, the cavity is 0.4 m deep at the centre
    assert c.nonconvex and 0.3 < c.concavity_m <= 0.4 + 1e-6 and c.empty_fraction == pytest.approx(0.512, abs=1e-6)
    carcass = trimesh.boolean.union([box_mesh(lo, hi) for lo, hi in carcass_boxes()], engine="manifold")
    c = convexity(carcass, 0.008)  # open front
    assert c.nonconvex and 0.1 < c.concavity_m < 0.2 and c.mesh_volume_m3 is not None and c.empty_fraction > 0.5
    assert not convexity(carcass, 1.0).nonconvex  # the threshold decides
    # an open triangle soup (the carcass's faces without the closing ones) still counts its cavity
    soup = trimesh.Trimesh(carcass.vertices, carcass.faces[carcass.triangles_center[:, 1] > -0.149], process=False)
    assert not soup.is_watertight
    c = convexity(soup, 0.008)
    assert c.nonconvex and c.mesh_volume_m3 is None and c.empty_fraction is not None


def test_overlap_with_the_real_shape():
    outer, inner = box_mesh((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)), box_mesh((-0.4, -0.4, -0.4), (0.4, 0.4, 0.4))
    hollow = trimesh.boolean.difference([outer, inner], engine="manifold")
    inside = box_mesh((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2))
    assert overlap_depth(hollow, inside) == 0.0  # in the void: no overlap with the real shape
    assert overlap_depth(hollow.convex_hull, inside) == pytest.approx(0.3, abs=0.02)  # the hull swallows it
    across = box_mesh((0.35, -0.1, -0.1), (0.6, 0.1, 0.1))  # crosses the 0.1 m wall
    assert overlap_depth(hollow, across) == pytest.approx(0.05, abs=0.01)
    q = SolidQuery(hollow)
    assert list(q.inside([[0, 0, 0], [0.45, 0, 0], [0.7, 0, 0]])) == [False, True, False]
    assert q.depth([[0.45, 0, 0]])[0] == pytest.approx(0.05, abs=1e-6)
