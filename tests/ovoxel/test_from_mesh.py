"""Mesh -> O-Voxel (TRELLIS.2 QEF converter): surface accuracy, flags, QEF, round trips."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from _ovoxel_helpers import box_mesh, mesh_chamfer, surface_distance

from funart.errors import ConfigError, InputError
from funart.geometry import Canonicalization
from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, ovoxel_quads, ovoxel_to_mesh
from funart.ovoxel.from_mesh import _full4, _solve_qef_in_cells, _triangle_box_overlap
from funart.procgen import generate_object


def _rotated(mesh: trimesh.Trimesh, seed: int = 0) -> trimesh.Trimesh:
    m = mesh.copy()
    m.apply_transform(trimesh.transformations.random_rotation_matrix(np.random.default_rng(seed).random(3)))
    return m


def _brute_force_flags(mesh: trimesh.Trimesh, canonical: Canonicalization, R: int) -> set[tuple[int, int, int, int]]:
    """Definition-level reference: for every interior grid line, every triangle it pierces."""
    G = (canonical.forward(mesh.vertices) + 0.5) * R
    out = set()
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for tri in G[mesh.faces]:
            for gb in range(1, R):
                for gc in range(1, R):
                    q = tri[:, [b, c]]
                    M = np.array([[q[1, 0] - q[0, 0], q[2, 0] - q[0, 0]], [q[1, 1] - q[0, 1], q[2, 1] - q[0, 1]]])
                    if abs(np.linalg.det(M)) < 1e-12:
                        continue
                    u, v = np.linalg.solve(M, [gb - q[0, 0], gc - q[0, 1]])
                    if u >= 0 and v >= 0 and u + v <= 1:
                        t = tri[0, a] + u * (tri[1, a] - tri[0, a]) + v * (tri[2, a] - tri[0, a])
                        k = int(np.floor(t))
                        if 0 <= k < R:
                            cell = [0, 0, 0]
                            cell[a], cell[b], cell[c] = k, gb - 1, gc - 1
                            out.add((*cell, a))
    return out


def test_flags_match_a_brute_force_scan():
    mesh = _rotated(trimesh.creation.icosphere(subdivisions=1, radius=0.3), seed=3)
    canon = Canonicalization.from_points(mesh.vertices, margin=0.9)
    R = 10
    ov = mesh_to_ovoxel(mesh, canon, MeshToOVoxelConfig(resolution=R))
    got = {(*map(int, ov.coords[i]), a) for i, a in zip(*np.nonzero(ov.flags))}
    assert got == _brute_force_flags(mesh, canon, R)
    # every active cell touches a flagged edge: the 4 cells around each flagged edge are active
    assert len(ovoxel_quads(ov)) == int(ov.flags.sum())


def test_box_vertices_on_surface_sharp_corners_and_watertight():
    mesh = box_mesh((0.4, 0.3, 0.2), (0.1, 0.2, 0.3))
    R = 32
    canon = Canonicalization.from_points(mesh.vertices, margin=0.8)  # box corners off the lattice
    ov = mesh_to_ovoxel(mesh, canon, MeshToOVoxelConfig(resolution=R))
    voxel = ov.voxel_size_m
    d = surface_distance(mesh, ov.positions_metric())
    assert np.median(d) < 1e-6 and d.max() < 0.01 * voxel  # the regulariser pulls edge cells slightly
    # QEF (unlike a centroid) puts the corner cells' vertices on the 8 box corners, exactly
    # without the regulariser
    corners = trimesh.bounds.corners(mesh.bounds)
    sharp = mesh_to_ovoxel(mesh, canon, MeshToOVoxelConfig(resolution=R, regularization_weight=0.0))
    for o, tol in ((ov, 0.01 * voxel), (sharp, 1e-6)):
        nearest = np.min(np.linalg.norm(o.positions_metric()[:, None] - corners[None], axis=2), axis=0)
        assert nearest.max() < tol
    out = ovoxel_to_mesh(ov)
    assert out.is_watertight and out.is_winding_consistent
    assert out.volume == pytest.approx(0.4 * 0.3 * 0.2, rel=1e-3)


def test_box_filling_the_cube_with_trellis_margin():
    mesh = box_mesh((0.5, 0.5, 0.5))
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=16))  # default canonical: 0.99999 margin
    assert ov.canonical.scale == pytest.approx(0.99999 / 0.5)
    out = ovoxel_to_mesh(ov)
    assert out.is_watertight
    assert out.volume == pytest.approx(0.125, rel=1e-3)


def test_sphere_vertices_on_mesh_and_round_trip_chamfer():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.25)
    R = 64
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=R))
    voxel = ov.voxel_size_m
    d = surface_distance(mesh, ov.positions_metric()[::3])
    assert np.median(d) < 0.02 * voxel and d.max() < 0.2 * voxel
    out = ovoxel_to_mesh(ov)
    assert out.is_watertight and out.volume > 0
    normals_out = np.einsum("ij,ij->i", out.face_normals, out.triangles_center)
    assert np.all(normals_out > 0)
    assert mesh_chamfer(mesh, out, n=2000) < 0.05 * voxel


def test_procedural_object_round_trip():
    obj = generate_object("base_cabinet", 0)
    mesh = obj.mesh_at()
    R = 64
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=R))
    voxel = ov.voxel_size_m
    d = surface_distance(mesh, ov.positions_metric()[::5])
    assert np.median(d) < 0.05 * voxel
    assert np.percentile(d, 95) < 0.5 * voxel
    out = ovoxel_to_mesh(ov)
    assert mesh_chamfer(mesh, out, n=2000) < 0.1 * voxel


def test_open_surface_uses_boundary_quadrics():
    # a single tilted square patch (4 boundary edges)
    v = np.array([[0, 0, 0], [1, 0, 0.3], [1, 1, 0.5], [0, 1, 0.2]], dtype=float) * 0.3
    patch = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)
    canon = Canonicalization(v.mean(0), 2.0)
    cfg = MeshToOVoxelConfig(resolution=32)
    ov = mesh_to_ovoxel(patch, canon, cfg)
    d = surface_distance(patch, ov.positions_metric())
    assert d.max() < 0.05 * ov.voxel_size_m
    no_boundary = mesh_to_ovoxel(patch, canon, MeshToOVoxelConfig(resolution=32, boundary_weight=0.0))
    np.testing.assert_array_equal(ov.coords, no_boundary.coords)
    assert not np.allclose(ov.vertices, no_boundary.vertices)  # the boundary term moved rim vertices


def test_qef_solution_stays_in_cell():
    # Q = |x - p|^2 with p outside the cell: the constrained minimiser is p clamped to the cell
    rng = np.random.default_rng(0)
    lo = rng.integers(0, 10, size=(50, 3)).astype(float)
    p = lo + rng.uniform(-1.5, 2.5, size=(50, 3))
    q10 = np.zeros((50, 10))
    q10[:, [0, 4, 7]] = 1.0  # xx, yy, zz
    q10[:, [3, 6, 8]] = -p  # x w, y w, z w
    q10[:, 9] = np.sum(p * p, axis=1)
    x = _solve_qef_in_cells(_full4(q10), lo)
    np.testing.assert_allclose(x, np.clip(p, lo, lo + 1), atol=1e-9)


def test_triangle_box_overlap():
    tri = np.array([[[0.2, 0.2, 0.5], [0.8, 0.2, 0.5], [0.2, 0.8, 0.5]]])
    assert _triangle_box_overlap(tri, np.array([[0.0, 0.0, 0.0]]))[0]
    assert not _triangle_box_overlap(tri, np.array([[0.0, 0.0, 1.0]]))[0]
    assert not _triangle_box_overlap(tri, np.array([[1.0, 1.0, 0.0]]))[0]  # bbox overlaps, triangle does not
    big = np.array([[[-5.0, -5.0, 0.3], [5.0, -5.0, 0.3], [0.0, 5.0, 0.3]]])
    assert _triangle_box_overlap(big, np.array([[0.0, 0.0, 0.0]]))[0]


def test_deterministic_and_face_order_invariant():
    mesh = _rotated(trimesh.creation.icosphere(subdivisions=3, radius=0.2), seed=1)
    cfg = MeshToOVoxelConfig(resolution=32)
    a = mesh_to_ovoxel(mesh, config=cfg)
    perm = np.random.default_rng(0).permutation(len(mesh.faces))
    b = mesh_to_ovoxel(trimesh.Trimesh(mesh.vertices, mesh.faces[perm], process=False), config=cfg)
    c = mesh_to_ovoxel(mesh, config=cfg)
    np.testing.assert_array_equal(a.coords, b.coords)
    np.testing.assert_array_equal(a.flags, b.flags)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-5)
    np.testing.assert_array_equal(a.vertices, c.vertices)


def test_bad_inputs():
    with pytest.raises(ConfigError):
        MeshToOVoxelConfig(boundary_weight=-1.0)
    with pytest.raises(InputError):
        mesh_to_ovoxel("not a mesh")  # type: ignore[arg-type]


@pytest.mark.slow
def test_100k_triangles_at_256_in_seconds():
    import time

    mesh = trimesh.creation.icosphere(subdivisions=6, radius=0.25)  # 81,920 faces
    v = mesh.vertices * (1 + 0.1 * np.sin(30 * mesh.vertices[:, [0]]))
    mesh = trimesh.Trimesh(v, mesh.faces)
    t0 = time.perf_counter()
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=256))
    assert time.perf_counter() - t0 < 60
    d = surface_distance(mesh, ov.positions_metric()[::50])
    assert np.median(d) < 0.05 * ov.voxel_size_m
