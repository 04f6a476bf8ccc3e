"""Surface pieces (the decomposition of open surfaces and the CoACD fallback): they follow the
surface, keep cavities open, stay tight on panels in any orientation; merge_boxes is exact."""

from __future__ import annotations

import numpy as np
import trimesh

from funart.export.fixtures import box
from funart.export.hulls import clean_hulls
from funart.export.surface_pieces import clip_triangles, surface_pieces, surface_points
from funart.export.voxels import merge_boxes


def _open_box(lo, hi, open_side=(2, 1)) -> trimesh.Trimesh:
    """A box surface without one face (axis, sign): single-sided panels, not a volume."""
    b = box(lo, hi)
    axis, sign = open_side
    keep = ~(sign * b.face_normals[:, axis] > 0.5)
    return trimesh.Trimesh(b.vertices, b.faces[keep], process=False)


def _hulls(mesh, pitch, solid=False):
    hulls, _ = clean_hulls(surface_pieces(mesh, pitch, solid=solid), 0.001)
    return hulls


def _inside_any(hulls, point) -> bool:
    return any(h.contains([point])[0] for h in hulls)


def test_merge_boxes_is_an_exact_partition():
    rng = np.random.default_rng(0)
    grid = rng.random((7, 6, 5)) < 0.4
    boxes = merge_boxes(grid)
    cover = np.zeros(grid.shape, dtype=int)
    for lo, hi in boxes:
        cover[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] += 1
    np.testing.assert_array_equal(cover, grid.astype(int))
    assert len(merge_boxes(np.ones((4, 5, 6), dtype=bool))) == 1


def test_clip_triangles_is_exact():
    tri = np.array([[[0.0, 0.0, 0.5], [2.0, 0.0, 0.5], [0.0, 2.0, 0.5]]])
    poly, count = clip_triangles(tri, np.array([[0.5, 0.5, 0.0]]), np.array([[1.0, 1.0, 1.0]]))
    corners = poly[0, : count[0]]
    np.testing.assert_allclose(corners.min(axis=0), [0.5, 0.5, 0.5])
    np.testing.assert_allclose(corners.max(axis=0), [1.0, 1.0, 0.5])  # the hypotenuse x + y = 2 is outside
    _, miss = clip_triangles(tri, np.array([[3.0, 3.0, 0.0]]), np.array([[4.0, 4.0, 1.0]]))
    assert miss[0] == 0


def test_surface_points_cover_every_triangle():
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    points, owner = surface_points(tri, 0.1)
    assert (owner == 0).all() and len(points) == 136  # ceil(sqrt(2) / 0.1) = 15 steps: 16 * 17 / 2 points
    assert {tuple(p) for p in tri[0]} <= {tuple(p) for p in points}


def test_an_open_drawer_stays_open_and_exact():
    drawer = _open_box((-0.2, -0.15, 0.0), (0.2, 0.15, 0.2))  # 5 single-sided panels, no top
    hulls = _hulls(drawer, 0.02)
    assert len(hulls) == 5  # one slab per panel
    assert not _inside_any(hulls, (0.0, 0.0, 0.1))  # the inside is free
    lo = np.min([h.bounds[0] for h in hulls], axis=0)
    hi = np.max([h.bounds[1] for h in hulls], axis=0)
    # the panels exactly, give or take half the 1 mm thickening of a flat piece
    assert np.all(lo <= drawer.bounds[0] + 1e-9) and np.all(lo >= drawer.bounds[0] - 0.0005 - 1e-9)
    assert np.all(hi >= drawer.bounds[1] - 1e-9) and np.all(hi <= drawer.bounds[1] + 0.0005 + 1e-9)


def test_a_hollow_closed_carcass_stays_hollow_and_a_solid_is_filled():
    outer = box((0, 0, 0), (0.6, 0.5, 0.8))
    inner = box((0.02, 0.02, 0.02), (0.58, 0.48, 0.78))
    walls = trimesh.Trimesh(np.concatenate([outer.vertices, inner.vertices]), np.concatenate([outer.faces, inner.faces[:, ::-1] + 8]), process=False)
    assert walls.is_watertight and walls.volume > 0  # a closed hollow shell: the void is outside the solid
    hulls = _hulls(walls, 0.01, solid=True)
    for void in [(0.3, 0.25, 0.4), (0.025, 0.025, 0.025), (0.575, 0.475, 0.775), (0.3, 0.025, 0.4)]:  # centre, inside corners
        assert not _inside_any(hulls, void), void
    corners = np.concatenate([h.vertices for h in hulls])
    _, dist, _ = trimesh.proximity.closest_point(walls, corners)
    assert np.all(walls.contains(corners) | (dist <= 0.0005 + 1e-9))  # inside the walls, or on them within the thickening
    surface, face = trimesh.sample.sample_surface(walls, 500, seed=0)
    assert all(_inside_any(hulls, p) for p in surface - 1e-5 * walls.face_normals[face])  # and covering them
    block = box((0, 0, 0), (0.1, 0.1, 0.1))
    assert _inside_any(_hulls(block, 0.01, solid=True), (0.05, 0.05, 0.05))


def test_a_tilted_panel_is_followed_exactly_not_by_a_staircase():
    panel = box((-0.3, -0.01, -0.2), (0.3, 0.01, 0.2))
    panel.apply_transform(trimesh.transformations.rotation_matrix(np.radians(25), [0, 0, 1]))
    hulls = _hulls(panel, 0.02, solid=True)
    corners = np.concatenate([h.vertices for h in hulls])
    _, dist, _ = trimesh.proximity.closest_point(panel, corners)
    assert np.all(panel.contains(corners) | (dist <= 0.0005 + 1e-9))  # no staircase corner sticks out
    surface, face = trimesh.sample.sample_surface(panel, 300, seed=0)
    assert all(_inside_any(hulls, p) for p in surface - 1e-5 * panel.face_normals[face])  # just inside the faces


def test_two_panels_sharing_a_box_stay_two_sheets():
    # a slot thinner than a cell: its floor and ceiling fall in one box of z-facing cells
    square = np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], dtype=np.float64)
    floor = trimesh.Trimesh(np.c_[square, np.zeros(4)], [[0, 1, 2], [0, 2, 3]], process=False)
    ceiling = trimesh.Trimesh(np.c_[square, np.full(4, 0.004)], [[0, 2, 1], [0, 3, 2]], process=False)
    slot = trimesh.util.concatenate([floor, ceiling])
    hulls = _hulls(slot, 0.05)
    assert not _inside_any(hulls, (0.1, 0.1, 0.002))  # the slot stays open
    assert _inside_any(hulls, (0.1, 0.1, 0.0)) and _inside_any(hulls, (0.1, 0.1, 0.004))
    merged, _ = clean_hulls(surface_pieces(slot, 0.05, sheets=False), 0.001)  # one piece per box: the slot filled
    assert _inside_any(merged, (0.1, 0.1, 0.002))
