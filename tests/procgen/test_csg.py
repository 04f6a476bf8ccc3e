"""CSG provenance and the joint sweep on analytic cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from trimesh.collision import CollisionManager

from funart.procgen.collision import Sweeper, _last_free
from funart.procgen.csg import box, cylinder, intersection_volume, tagged, to_trimesh, union_all
from funart.scene import ArticulatedObject, Joint, Part


def test_union_and_cut_tags_exactly_the_tool_faces():
    panel = box((0, 0, 0), (0.5, 0.02, 0.7))
    bar = tagged(union_all([box((0.40, -0.03, 0.50), (0.42, 0.001, 0.51)), box((0.40, -0.03, 0.60), (0.42, 0.001, 0.61)),
                            cylinder((0.41, -0.035, 0.48), (0.41, -0.035, 0.63), 0.006, 16)]), "bar")
    recess = tagged(box((0.05, -0.01, 0.30), (0.15, 0.008, 0.34)), "recess")
    tm = to_trimesh((panel + bar) - recess)
    m = tm.mesh
    assert m.is_watertight and m.is_winding_consistent and m.body_count == 1
    for tag, tool in (("bar", bar), ("recess", recess)):
        faces = tm.faces_of(tag)
        lo, hi = tool.bounds
        v = m.vertices[m.faces[faces]].reshape(-1, 3)
        assert len(faces) > 0 and np.all(v >= lo - 1e-9) and np.all(v <= hi + 1e-9)
        others = np.setdiff1d(np.arange(len(m.faces)), faces)
        c = m.triangles_center[others]
        assert not np.any(np.all((c > lo + 0.002) & (c < hi - 0.002), axis=1))
    # the recess leaves 4 walls + a floor: its faces' area is exactly that of the cut surfaces
    rec_area = m.area_faces[tm.faces_of("recess")].sum()
    assert rec_area == pytest.approx(0.1 * 0.04 + 2 * (0.1 + 0.04) * 0.008, rel=1e-9)
    # untouched panel volume minus recess plus handle
    assert m.volume == pytest.approx(0.5 * 0.02 * 0.7 - 0.1 * 0.04 * 0.008 + (panel + bar).volume - panel.volume, rel=1e-6)


def test_tags_survive_rigid_transforms():
    T = trimesh.transformations.rotation_matrix(0.3, [1, 0, 0], [0, 0, 0.1])
    s = (box((0, 0, 0), (0.1, 0.1, 0.1)) + tagged(box((0.02, -0.02, 0.02), (0.08, 0.001, 0.08)), "grip")).transform(T)
    tm = to_trimesh(s)
    faces = tm.faces_of("grip")
    assert len(faces) == 10  # 5 faces of the grip block outside the cube, 2 triangles each
    assert tm.mesh.area_faces[faces].sum() == pytest.approx(0.06 * 0.06 + 4 * 0.06 * 0.02, rel=1e-9)


def test_intersection_volume_of_boxes():
    a = to_trimesh(box((0, 0, 0), (1, 1, 1))).mesh
    b = to_trimesh(box((0.5, 0.5, 0.5), (2, 2, 2))).mesh
    c = to_trimesh(box((1.001, 0, 0), (2, 1, 1))).mesh
    assert intersection_volume(a, b) == pytest.approx(0.125)
    assert intersection_volume(a, c) == 0.0


def test_last_free_bisects_to_tolerance():
    assert _last_free(lambda q: q < 0.7371, 1.5, 0.01, 1e-6) == pytest.approx(0.7371, abs=1e-6)
    assert _last_free(lambda q: q > -0.25, -1.0, 0.01, 1e-6) == pytest.approx(-0.25, abs=1e-6)
    assert _last_free(lambda q: True, 1.2, 0.01, 1e-6) == 1.2


def test_sweep_finds_the_analytic_contact_angle():
    """A 0.5 m plate hinged on the z axis swings toward a wall at y = -0.3: the far corner
    (0.5, 0, .) touches it at asin(0.3 / 0.5)."""
    plate = to_trimesh(box((0.0, 0.0, 0.0), (0.5, 0.01, 0.5))).mesh
    base = to_trimesh(box((-0.3, 0.05, 0.0), (-0.1, 0.2, 0.5))).mesh
    obj = ArticulatedObject("plate", "test", base_mesh=base, parts=[
        Part("door0", "door", Joint("revolute", (0, 0, -1), (0, 0, 0), 0.0, 2.0), mesh=plate)])
    wall = CollisionManager()
    wall.add_object("wall", to_trimesh(box((-1, -0.5, -1), (1, -0.3, 1))).mesh)
    sw = Sweeper(obj, "door0", wall, np.eye(4))
    lo, hi = sw.free_range()
    assert lo == 0.0 and hi == pytest.approx(math.asin(0.3 / 0.5), abs=0.0002 / 0.5 + 1e-6)
    assert sw.contacts(hi + 0.01) == ["wall"]
    assert sw.n_queries < 250
