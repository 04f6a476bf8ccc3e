"""Direct TSDF -> O-Voxel on analytic fields: accuracy, flags, unobserved space, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from _ovoxel_helpers import canonical_for_bounds

from funart.errors import ConfigError, InputError
from funart.geometry import Canonicalization
from funart.ovoxel import TSDFSampler, TSDFToOVoxelConfig, ovoxel_quads, ovoxel_to_mesh, tsdf_to_ovoxel, tsdf_to_ovoxel_with_stats
from funart.ovoxel.analytic import BoxSDF, GridTSDF, PlaneSDF, SphereSDF

CENTRE = np.array([1.0, 2.0, 0.5])


def _sphere(observed=None, truncation=0.04):
    return SphereSDF(centre=tuple(CENTRE), radius_m=0.25, truncation_m=truncation, observed=observed)


def _sphere_canonical():
    return canonical_for_bounds(CENTRE - 0.25, CENTRE + 0.25)


class CountingSampler:
    """Wraps a sampler and records every point it is asked for."""

    def __init__(self, inner):
        self.inner = inner
        self.points = []

    def sample(self, points_world):
        self.points.append(np.array(points_world))
        return self.inner.sample(points_world)


def test_sphere_dual_vertices_on_surface_and_mesh_watertight(rng):
    sdf = _sphere()
    R = 64
    ov = tsdf_to_ovoxel(sdf, sdf.surface_points(5000, rng), _sphere_canonical(), TSDFToOVoxelConfig(resolution=R))
    err = sdf.distance(ov.positions_metric())
    voxel = ov.voxel_size_m
    assert len(ov) > 1000
    assert np.median(err) < 0.05 * voxel
    assert err.max() < 0.5 * voxel
    mesh = ovoxel_to_mesh(ov)
    assert mesh.is_watertight and mesh.is_winding_consistent
    # every flag became a quad (closed shape, all 4 cells active) and the faces point outward
    assert len(ovoxel_quads(ov)) == int(ov.flags.sum())
    normals_out = np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles_center - CENTRE)
    assert np.all(normals_out > 0)
    assert mesh.volume == pytest.approx(4.0 / 3.0 * np.pi * 0.25**3, rel=0.01)
    assert np.median(sdf.distance(mesh.vertices)) < 0.05 * voxel


def test_box_dual_vertices_on_surface(rng):
    box = BoxSDF(centre=(0.3, -0.2, 0.4), half_extents_m=(0.2, 0.15, 0.1), truncation_m=0.05)
    canon = canonical_for_bounds(np.array([0.1, -0.35, 0.3]), np.array([0.5, -0.05, 0.5]))
    ov = tsdf_to_ovoxel(box, box.surface_points(20000, rng), canon, TSDFToOVoxelConfig(resolution=64))
    err = box.distance(ov.positions_metric())
    assert np.median(err) < 0.01 * ov.voxel_size_m
    assert np.percentile(err, 99) < 0.5 * ov.voxel_size_m
    mesh = ovoxel_to_mesh(ov)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(0.4 * 0.3 * 0.2, rel=0.03)


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.3, -0.2, 0.93)])
def test_plane_crossings_are_exact(rng, normal):
    n = np.asarray(normal) / np.linalg.norm(normal)
    point = np.array([0.013, -0.021, 0.0071])
    plane = PlaneSDF(point=tuple(point), normal=tuple(n))
    # surface points on the plane within a 0.2 m disc
    u = np.cross(n, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ab = rng.uniform(-0.1, 0.1, size=(3000, 2))
    pts = point + ab[:, :1] * u + ab[:, 1:] * v
    canon = Canonicalization(point + [0.004, -0.007, 0.0123], 2.0)  # plane off the lattice
    R = 32
    ov = tsdf_to_ovoxel(plane, pts, canon, TSDFToOVoxelConfig(resolution=R))
    # the SDF is linear along every edge, so each crossing (and each centroid) lies on the plane
    err = plane.distance(ov.positions_metric())
    assert err.max() < 1e-5 * ov.voxel_size_m
    if normal == (0.0, 0.0, 1.0):
        # lambda = d0 / (d0 - d1): the height of the plane inside its cell, for every active cell
        z_grid = (canon.forward(point[None])[0, 2] + 0.5) * R
        np.testing.assert_allclose(ov.vertices[:, 2], z_grid - np.floor(z_grid), atol=1e-5)
        assert np.all(ov.coords[:, 2] == int(np.floor(z_grid)))
        assert ov.flags[:, 2].any() and not ov.flags[:, :2].any()
        assert np.all(ov.outward_positive[ov.flags[:, 2], 2])  # outside is +z


def test_unobserved_half_creates_nothing(rng):
    def observed(p):
        return p[:, 0] < CENTRE[0]

    sdf_full = _sphere()
    sdf_half = _sphere(observed=observed)
    pts = sdf_full.surface_points(20000, rng)  # points everywhere, also in unobserved space
    cfg = TSDFToOVoxelConfig(resolution=64)
    full = tsdf_to_ovoxel(sdf_full, pts, _sphere_canonical(), cfg)
    half = tsdf_to_ovoxel(sdf_half, pts, _sphere_canonical(), cfg)
    x = half.positions_metric()[:, 0]
    assert np.all(x < CENTRE[0])
    # every crossed edge has both ends observed: the cells' min corners are in observed space
    min_corner_x = half.canonical.inverse(half.coords / half.resolution - 0.5)[:, 0]
    assert np.all(min_corner_x < CENTRE[0])
    assert 0.4 * len(full) < len(half) < 0.6 * len(full)
    # away from the cut the result equals the fully observed one
    keep_full = full.positions_metric()[:, 0] < CENTRE[0] - 2 * full.voxel_size_m
    keep_half = x < CENTRE[0] - 2 * full.voxel_size_m
    np.testing.assert_array_equal(full.coords[keep_full], half.coords[keep_half])
    np.testing.assert_allclose(full.vertices[keep_full], half.vertices[keep_half])


def test_fully_unobserved_gives_empty(rng):
    sdf = _sphere(observed=lambda p: np.zeros(len(p), bool))
    ov = tsdf_to_ovoxel(sdf, sdf.surface_points(500, rng), _sphere_canonical(), TSDFToOVoxelConfig(resolution=32))
    assert len(ov) == 0 and ovoxel_to_mesh(ov).faces.shape == (0, 3)


def test_only_near_instance_points(rng):
    # two spheres in one TSDF; the points of one select only that one
    a = _sphere()
    b = SphereSDF(centre=tuple(CENTRE + [0.6, 0, 0]), radius_m=0.1)

    class Union:
        def sample(self, p):
            da, _ = a.sample(p)
            db, _ = b.sample(p)
            return np.minimum(da, db), np.ones(len(p), bool)

    canon = canonical_for_bounds(CENTRE - 0.4, CENTRE + [1.0, 0.4, 0.4])
    ov = tsdf_to_ovoxel(Union(), a.surface_points(20000, rng), canon, TSDFToOVoxelConfig(resolution=64))
    assert np.all(np.linalg.norm(ov.positions_metric() - CENTRE, axis=1) < 0.3)


def test_corners_sampled_once_and_in_world_frame(rng):
    sdf = _sphere()
    counting = CountingSampler(sdf)
    ov, stats = tsdf_to_ovoxel_with_stats(
        counting, sdf.surface_points(3000, rng), _sphere_canonical(), TSDFToOVoxelConfig(resolution=32, sample_chunk=5000)
    )
    pts = np.concatenate(counting.points)
    assert len(counting.points) > 1  # chunked
    assert len(np.unique(pts, axis=0)) == len(pts) == stats.corners_sampled
    # the corners are lattice points of the canonical grid mapped back to the world
    g = (ov.canonical.forward(pts) + 0.5) * 32
    np.testing.assert_allclose(g, np.round(g), atol=1e-9)
    assert stats.active_cells == len(ov)
    assert isinstance(sdf, TSDFSampler)


def test_deterministic_and_independent_of_point_order(rng):
    sdf = _sphere()
    pts = sdf.surface_points(4000, rng)
    cfg = TSDFToOVoxelConfig(resolution=48)
    a = tsdf_to_ovoxel(sdf, pts, _sphere_canonical(), cfg)
    b = tsdf_to_ovoxel(sdf, pts[::-1].copy(), _sphere_canonical(), cfg)
    for name in ("coords", "vertices", "flags", "outward_positive"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_grid_tsdf_trilinear_matches_half_voxel_claim(rng):
    # A 1 cm fused-TSDF stand-in: dual vertices within half a TSDF voxel of the true surface.
    sdf = SphereSDF(centre=(0.0, 0.0, 0.3), radius_m=0.2)
    grid = GridTSDF.from_sdf(sdf, [-0.3, -0.3, 0.0], [0.3, 0.3, 0.6], 0.01, truncation_m=0.04)
    ov = tsdf_to_ovoxel(grid, sdf.surface_points(5000, rng), config=TSDFToOVoxelConfig(resolution=64))
    err = sdf.distance(ov.positions_metric())
    assert np.median(err) < 0.5 * 0.01
    # default canonical = points' bbox with TRELLIS.2's margin
    assert ov.canonical.scale == pytest.approx(0.99999 / 0.4, rel=0.02)


def test_bad_inputs():
    with pytest.raises(ConfigError):
        TSDFToOVoxelConfig(resolution=1)
    with pytest.raises(InputError, match="empty"):
        tsdf_to_ovoxel(_sphere(), np.zeros((0, 3)))

    class Broken:
        def sample(self, p):
            return np.zeros(3)

    with pytest.raises(InputError, match="sample"):
        tsdf_to_ovoxel(Broken(), np.zeros((4, 3)) + CENTRE, _sphere_canonical(), TSDFToOVoxelConfig(resolution=8))


def test_growth_fills_gaps_between_sparse_points(rng):
    sdf = _sphere()
    cfg = TSDFToOVoxelConfig(resolution=64)
    dense = tsdf_to_ovoxel(sdf, sdf.surface_points(20000, rng), _sphere_canonical(), cfg)
    sparse_pts = sdf.surface_points(40, rng)  # ~9 cm apart: far more than the 2-cell neighbourhood
    holes = tsdf_to_ovoxel(sdf, sparse_pts, _sphere_canonical(), cfg)
    assert len(holes) < 0.5 * len(dense) and not ovoxel_to_mesh(holes).is_watertight
    grown, stats = tsdf_to_ovoxel_with_stats(
        sdf, sparse_pts, _sphere_canonical(), TSDFToOVoxelConfig(resolution=64, grow_m=0.3)
    )
    assert stats.grow_steps > 0
    np.testing.assert_array_equal(grown.coords, dense.coords)
    np.testing.assert_array_equal(grown.flags, dense.flags)
    np.testing.assert_allclose(grown.vertices, dense.vertices)
    assert ovoxel_to_mesh(grown).is_watertight


def test_growth_stays_within_reach_of_the_points(rng):
    a = _sphere()
    b = SphereSDF(centre=tuple(CENTRE + [0.55, 0, 0]), radius_m=0.15)  # 15 cm from the first

    class Union:
        def sample(self, p):
            return np.minimum(a.sample(p)[0], b.sample(p)[0]), np.ones(len(p), bool)

    canon = canonical_for_bounds(CENTRE - 0.3, CENTRE + [0.7, 0.3, 0.3])
    cfg = TSDFToOVoxelConfig(resolution=64, grow_m=0.1)
    ov = tsdf_to_ovoxel(Union(), a.surface_points(400, rng), canon, cfg)
    r = np.linalg.norm(ov.positions_metric() - CENTRE, axis=1)
    assert np.all(np.abs(r - 0.25) < 0.02)
    assert ovoxel_to_mesh(ov).is_watertight
