"""O-Voxel -> mesh: TRELLIS.2 quad neighbours, diagonal choice, orientation."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.geometry import Canonicalization
from funart.ovoxel import MeshToOVoxelConfig, OVoxel, mesh_to_ovoxel, ovoxel_quads, ovoxel_to_mesh, split_quads
from funart.ovoxel.grid import EDGE_NEIGHBOUR_OFFSETS

CANON = Canonicalization(np.zeros(3), 1.0)


def _one_flag(axis: int, outward_positive: bool | None, lift: float = 0.0) -> OVoxel:
    """Four cells around one a-edge, the flag on the cell whose max corner touches it."""
    base = np.array([2, 2, 2])
    coords = base + EDGE_NEIGHBOUR_OFFSETS[axis]
    verts = np.full((4, 3), 0.5, dtype=np.float32)
    verts[2, axis] += lift  # bend the quad along one diagonal
    flags = np.zeros((4, 3), bool)
    flags[0, axis] = True
    op = None if outward_positive is None else np.where(flags, outward_positive, False)
    return OVoxel.from_unsorted(coords, verts, flags, 6, CANON, op)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_quad_winding_follows_trellis_offsets_and_orientation(axis):
    # TRELLIS.2's offset order winds each quad with its normal toward -axis ...
    plain = ovoxel_to_mesh(_one_flag(axis, None), frame="canonical", fix_orientation=False)
    assert len(plain.faces) == 2
    assert np.all(plain.face_normals[:, axis] < -0.99)
    # ... and outward_positive flips it so the outside (+axis) sees counter-clockwise triangles
    out_plus = ovoxel_to_mesh(_one_flag(axis, True), frame="canonical")
    assert np.all(out_plus.face_normals[:, axis] > 0.99)
    out_minus = ovoxel_to_mesh(_one_flag(axis, False), frame="canonical")
    assert np.all(out_minus.face_normals[:, axis] < -0.99)


def test_quads_reference_the_four_edge_cells():
    ov = _one_flag(0, None)
    q = ovoxel_quads(ov)
    assert q.shape == (1, 4)
    np.testing.assert_array_equal(ov.coords[q[0]] - ov.coords[q[0][0]], EDGE_NEIGHBOUR_OFFSETS[0])


def test_missing_neighbour_drops_the_quad():
    ov = _one_flag(2, True)
    keep = np.array([True, True, True, False])
    part = OVoxel(ov.coords[keep], ov.vertices[keep], ov.flags[keep], 6, CANON, ov.outward_positive[keep])
    assert len(ovoxel_quads(part)) == 0


def test_split_takes_the_diagonal_with_better_normal_agreement():
    # fold along 1-3: triangles (0,1,3), (1,2,3) have normal cosine 0.577 vs 0.5 for the 0-2 split
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 0.0]])
    tris = split_quads(v, np.array([[0, 1, 2, 3]]))
    assert {tuple(sorted(map(int, t))) for t in tris} == {(0, 1, 3), (1, 2, 3)}
    v2 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    tris2 = split_quads(v2, np.array([[0, 1, 2, 3]]))
    assert {tuple(sorted(map(int, t))) for t in tris2} == {(0, 1, 2), (0, 2, 3)}
    # both splits keep the quad's winding
    for t in (tris, tris2):
        m = trimesh.Trimesh(v, t, process=False)
        assert np.all(m.face_normals[:, 2] > 0)


def test_frames_and_vertex_row_correspondence():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    mesh.apply_translation([1.0, 2.0, 3.0])
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=32))
    metric = ovoxel_to_mesh(ov, frame="metric")
    canon = ovoxel_to_mesh(ov, frame="canonical")
    np.testing.assert_allclose(metric.vertices, ov.positions_metric())
    np.testing.assert_allclose(canon.vertices, ov.positions_canonical())
    np.testing.assert_array_equal(metric.faces, canon.faces)
    with pytest.raises(ValueError):
        ovoxel_to_mesh(ov, frame="world")  # type: ignore[arg-type]


def test_without_orientation_fix_normals_makes_closed_meshes_outward():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=32))
    bare = OVoxel(ov.coords, ov.vertices, ov.flags, ov.resolution, ov.canonical, None)
    out = ovoxel_to_mesh(bare)
    assert out.is_watertight and out.is_winding_consistent and out.volume > 0
