"""Mesh clean-up before decomposition: triangle soups welded, degenerate and back-to-back faces
dropped, components split, convexity and axis alignment measured (meshes built in code)."""

from __future__ import annotations

import numpy as np
import trimesh

from funart.export.fixtures import box
from funart.export.meshprep import aligned_fraction, clean_mesh, decimate, hull_gap_m, is_solid, split_components


def soup(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as a triangle soup: every face with its own three vertices."""
    return trimesh.Trimesh(mesh.triangles.reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3), process=False)


def double_sided(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Every face twice, back to back, as PartNet-Mobility OBJs have them."""
    return trimesh.Trimesh(mesh.vertices, np.concatenate([mesh.faces, mesh.faces[:, ::-1]]), process=False)


def test_a_double_sided_soup_welds_back_into_one_closed_box():
    closed = box((0, 0, 0), (0.3, 0.2, 0.1))
    raw = soup(double_sided(closed))
    assert not raw.is_watertight and len(raw.split(only_watertight=False)) == 24  # what the old code saw: 2-face pieces
    clean = clean_mesh(raw, 1e-5)
    assert len(clean.mesh.faces) == 12 and len(clean.mesh.vertices) == 8
    assert clean.merged_vertices == 72 - 8 and clean.duplicate_faces == 12 and clean.degenerate_faces == 0
    (part,) = split_components(clean.mesh)
    assert is_solid(part) and np.isclose(part.volume, 0.006)
    assert "welded 64 duplicate vertices" in clean.notes()


def test_degenerate_faces_are_dropped_and_the_order_kept():
    m = box((0, 0, 0), (1, 1, 1))
    v = np.concatenate([m.vertices, [[2.0, 2.0, 2.0], [2.0, 2.0, 2.0 + 1e-7]]])
    faces = np.concatenate([m.faces, [[8, 8, 0], [8, 9, 1]]])  # a repeated corner; a sliver of ~5e-8 m^2
    clean = clean_mesh(trimesh.Trimesh(v, faces, process=False), 1e-5)
    assert clean.degenerate_faces == 2 and len(clean.mesh.faces) == 12
    np.testing.assert_array_equal(clean.mesh.vertices, m.vertices)  # first-use order, unused vertices gone


def test_components_are_split_in_order_and_closed_ones_oriented():
    a, b = box((0, 0, 0), (0.1, 0.1, 0.1)), box((0.5, 0, 0), (0.6, 0.1, 0.2))
    inverted = trimesh.Trimesh(b.vertices, b.faces[:, ::-1], process=False)
    parts = split_components(trimesh.util.concatenate([a, inverted]))
    assert [len(p.faces) for p in parts] == [12, 12]
    assert np.isclose(parts[0].volume, 0.001) and np.isclose(parts[1].volume, 0.002)  # turned outward


def test_hull_gap_tells_a_closed_box_from_an_open_one():
    closed = box((0, 0, 0), (0.4, 0.3, 0.2))
    assert hull_gap_m(closed, closed.convex_hull) == 0.0
    top = closed.face_normals[:, 2] > 0.5
    drawer = trimesh.Trimesh(closed.vertices, closed.faces[~top], process=False)  # no top: an open box
    assert not drawer.is_watertight
    gap = hull_gap_m(drawer, drawer.convex_hull)
    assert 0.1 < gap <= 0.151  # the middle of the missing top is ~0.15 m from the nearest wall
    panel = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    hull = trimesh.convex.convex_hull(np.concatenate([panel.vertices, panel.vertices + [0, 0, 1e-3]]))
    assert hull_gap_m(panel, hull) <= 1e-3 + 1e-9  # a flat panel is its own (thickened) hull


def test_aligned_fraction():
    assert aligned_fraction(box((0, 0, 0), (1, 2, 3))) == 1.0
    turned = box((0, 0, 0), (1, 2, 3))
    turned.apply_transform(trimesh.transformations.rotation_matrix(np.radians(30), [0, 0, 1]))
    assert np.isclose(aligned_fraction(turned), 2 * 1 * 2 / turned.area)  # only top and bottom stay aligned
    cylinder = trimesh.creation.cylinder(0.1, 0.5, sections=64)
    assert aligned_fraction(cylinder) < 0.4


def test_decimation_keeps_a_closed_solid_or_gives_up():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.1)  # 5120 faces
    small = decimate(sphere, 1500)
    assert small is not None and len(small.faces) <= 1500 and is_solid(small)
    assert abs(small.volume - sphere.volume) <= 0.02 * sphere.volume
    assert decimate(sphere, 20) is None  # an icosahedron-like blob loses far more than 2 % of the volume


def test_hull_gap_stops_early_with_a_lower_bound():
    closed = box((0, 0, 0), (0.4, 0.3, 0.2))
    drawer = trimesh.Trimesh(closed.vertices, closed.faces[closed.face_normals[:, 2] < 0.5], process=False)
    full = hull_gap_m(drawer, drawer.convex_hull)
    early = hull_gap_m(drawer, drawer.convex_hull, stop_above_m=0.003)
    assert 0.003 < early <= full  # past the tolerance: enough to know the hull is not the drawer
    assert hull_gap_m(drawer, drawer.convex_hull, stop_above_m=1.0) == full
