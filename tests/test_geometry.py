"""funart.geometry: transforms, rotations, the canonical frame and grid, the shared grasp frame."""

from __future__ import annotations

import numpy as np
import pytest

from funart.geometry import (
    ROUND_RATIO,
    Canonicalization,
    as_transform,
    canonical_to_grid,
    cell_centres,
    compose,
    frame_from_xz,
    grasp_frame,
    grid_to_canonical,
    invert_transform,
    is_rigid,
    make_transform,
    matrix_from_quat,
    matrix_from_rpy,
    outward_normal,
    point_line_distance,
    quat_from_matrix,
    rotation_about_axis,
    rotation_between,
    rpy_from_matrix,
    transform_directions,
    transform_points,
    triangle_samples,
    unit,
)


def test_in_frame_takes_points_of_the_translated_frame():
    rng = np.random.default_rng(0)
    tau = Canonicalization(np.array([1.0, 2.0, 0.5]), 0.8)
    T = make_transform(translation=(0.9, 1.7, 0.1))
    x_obj = rng.normal(size=(20, 3))
    x_world = x_obj + T[:3, 3]
    local = tau.in_frame(T)
    np.testing.assert_allclose(local.forward(x_obj), tau.forward(x_world))
    np.testing.assert_allclose(local.inverse(tau.forward(x_world)), x_obj)
    assert local.scale == tau.scale


def test_in_frame_refuses_a_rotated_frame():
    T = make_transform(translation=(0.0, 0.0, 0.0))
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    with pytest.raises(ValueError, match="translation-only"):
        Canonicalization(np.zeros(3), 1.0).in_frame(T)


# ------------------------------------------------------------------------------------------------
# rigid transforms
# ------------------------------------------------------------------------------------------------
def _random_rigid(rng) -> np.ndarray:
    return make_transform(rotation_about_axis(rng.normal(size=3), rng.uniform(-np.pi, np.pi)), rng.normal(size=3))


def test_as_transform_is_the_one_none_means_identity():
    np.testing.assert_array_equal(as_transform(None), np.eye(4))
    T = make_transform(translation=(1, 2, 3))
    assert as_transform(T) is T  # float64 (4, 4) passes through uncopied
    np.testing.assert_array_equal(as_transform(T.tolist()), T)
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        as_transform(np.eye(3))


def test_invert_and_compose_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        T_a_b, T_b_c = _random_rigid(rng), _random_rigid(rng)
        np.testing.assert_allclose(invert_transform(T_a_b) @ T_a_b, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(invert_transform(T_a_b), np.linalg.inv(T_a_b), atol=1e-12)
        T_a_c = compose(T_a_b, T_b_c)
        np.testing.assert_allclose(T_a_c, T_a_b @ T_b_c, atol=1e-15)
        np.testing.assert_allclose(invert_transform(T_a_c), compose(invert_transform(T_b_c), invert_transform(T_a_b)), atol=1e-12)
    np.testing.assert_array_equal(compose(), np.eye(4))


def test_points_move_directions_only_turn():
    T = make_transform(rotation_about_axis((0, 0, 1), np.pi / 2), (1.0, 0.0, 0.0))
    np.testing.assert_allclose(transform_points(T, [[1.0, 0, 0]]), [[1.0, 1.0, 0]], atol=1e-12)
    np.testing.assert_allclose(transform_directions(T, [1.0, 0, 0]), [0.0, 1.0, 0], atol=1e-12)
    np.testing.assert_allclose(transform_directions(T, [[1.0, 0, 0], [0, 0, 2.0]]), [[0, 1.0, 0], [0, 0, 2.0]], atol=1e-12)
    pts = np.random.default_rng(2).normal(size=(5, 3))
    np.testing.assert_allclose(transform_points(invert_transform(T), transform_points(T, pts)), pts, atol=1e-12)


def test_point_line_distance_and_is_rigid():
    d = point_line_distance(np.array([[0, 3.0, 4.0], [7.0, 0, 0]]), (5.0, 0, 0), (2.0, 0, 0))  # the x axis
    np.testing.assert_allclose(d, [5.0, 0.0])
    assert point_line_distance(np.array([1.0, 1.0, 0]), np.zeros(3), (0, 0, 1.0)) == pytest.approx(np.sqrt(2))
    assert is_rigid(make_transform(rotation_about_axis((1, 2, 3), 0.4), (1, 2, 3)))
    assert not is_rigid(np.diag([1.0, 1.0, -1.0, 1.0]))  # a reflection
    assert not is_rigid(np.diag([2.0, 1.0, 1.0, 1.0])) and not is_rigid(np.eye(3))


def test_unit_and_frame_from_xz():
    np.testing.assert_allclose(unit([0, 3.0, 4.0]), [0, 0.6, 0.8])
    with pytest.raises(ValueError, match="axis"):
        unit([0, 0, 0], "axis")
    T = frame_from_xz((1.0, 0.0, 0.3), (0.0, -2.0, 0.0), (0.1, 0.2, 0.3))
    assert is_rigid(T)
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0])
    np.testing.assert_allclose(T[:3, 0], unit([1.0, 0.0, 0.3]))  # already orthogonal to z
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="parallel"):
        frame_from_xz((0, 1.0, 0), (0, -1.0, 0))


# ------------------------------------------------------------------------------------------------
# rotations: quaternions (w, x, y, z) and URDF roll-pitch-yaw
# ------------------------------------------------------------------------------------------------
def test_quaternion_round_trip_and_conventions():
    rng = np.random.default_rng(3)
    for _ in range(50):
        R = rotation_about_axis(rng.normal(size=3), rng.uniform(-np.pi, np.pi))
        q = quat_from_matrix(R)
        assert q[0] >= 0 and np.isclose(np.linalg.norm(q), 1.0)
        np.testing.assert_allclose(matrix_from_quat(q), R, atol=1e-12)
        np.testing.assert_allclose(matrix_from_quat(-q), R, atol=1e-12)  # q and -q: the same rotation
        np.testing.assert_allclose(quat_from_matrix(matrix_from_quat(3.0 * q)), q, atol=1e-12)  # normalised first
    # scalar first: a quarter turn about z is (cos 45, 0, 0, sin 45); a half turn (0, 0, 0, 1)
    np.testing.assert_allclose(quat_from_matrix(rotation_about_axis([0, 0, 1], np.pi / 2)), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(quat_from_matrix(rotation_about_axis([0, 0, 1], np.pi)), [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(quat_from_matrix(np.eye(3)), [1, 0, 0, 0])
    with pytest.raises(ValueError, match="quaternion"):
        matrix_from_quat([0, 0, 0, 0])


def test_quaternions_match_mujoco():
    mujoco = pytest.importorskip("mujoco")
    rng = np.random.default_rng(4)
    for _ in range(20):
        R = rotation_about_axis(rng.normal(size=3), rng.uniform(-np.pi, np.pi))
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(quat_from_matrix(R), q, atol=1e-12)
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        np.testing.assert_allclose(matrix_from_quat(q), mat.reshape(3, 3), atol=1e-12)


def test_rpy_round_trip_and_gimbal_lock():
    rng = np.random.default_rng(0)
    for _ in range(20):
        R = rotation_about_axis(rng.normal(size=3), rng.uniform(-np.pi, np.pi))
        rpy = rpy_from_matrix(R)
        Rz, Ry, Rx = (rotation_about_axis(a, v) for a, v in (([0, 0, 1], rpy[2]), ([0, 1, 0], rpy[1]), ([1, 0, 0], rpy[0])))
        np.testing.assert_allclose(Rz @ Ry @ Rx, R, atol=1e-9)  # R = Rz(yaw) Ry(pitch) Rx(roll)
        np.testing.assert_allclose(matrix_from_rpy(rpy), R, atol=1e-9)
    np.testing.assert_allclose(matrix_from_rpy([0.3, 0, 0]), rotation_about_axis([1, 0, 0], 0.3))
    locked = matrix_from_rpy([0.4, np.pi / 2, 0.1])
    rpy = rpy_from_matrix(locked)
    assert rpy[0] == 0.0 and rpy[1] == pytest.approx(np.pi / 2)  # roll folded into yaw
    np.testing.assert_allclose(matrix_from_rpy(rpy), locked, atol=1e-9)


def test_rotation_between_any_pair():
    rng = np.random.default_rng(1)
    x = np.array([1.0, 0, 0])
    for b in [*rng.normal(size=(10, 3)), (1, 0, 0), (-1, 0, 0), (0, 0, -1)]:
        b = unit(b)
        R = rotation_between(x, b)
        np.testing.assert_allclose(R @ x, b, atol=1e-12)
        assert is_rigid(make_transform(R), tol=1e-12)


# ------------------------------------------------------------------------------------------------
# the O-Voxel grid
# ------------------------------------------------------------------------------------------------
def test_grid_canonical_round_trip_and_cell_centres():
    R = 64
    g = np.random.default_rng(5).uniform(0, R, size=(10, 3))
    np.testing.assert_allclose(canonical_to_grid(grid_to_canonical(g, R), R), g, atol=1e-12)
    np.testing.assert_allclose(grid_to_canonical([[0, 0, 0], [R, R, R]], R), [[-0.5] * 3, [0.5] * 3])
    np.testing.assert_allclose(cell_centres([[0, 0, 0], [R - 1, 0, 31]], R), [[-0.5 + 0.5 / R] * 3, [0.5 - 0.5 / R, -0.5 + 0.5 / R, 0.0 - 0.5 / R]])
    # a cell's centre lies in the cell the grid maps it back to
    coords = np.array([[3, 7, 63]])
    np.testing.assert_array_equal(np.floor(canonical_to_grid(cell_centres(coords, R), R)).astype(int), coords)


# ------------------------------------------------------------------------------------------------
# the grasp frame (ground truth and predictions share it)
# ------------------------------------------------------------------------------------------------
def _bar(n=400, length=0.2, width=0.02, y=-0.3, seed=0, vertical=False):
    """Points of a flat bar handle on the front (z = -Y) of an object centred at the origin."""
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-length / 2, length / 2, n), rng.uniform(-width / 2, width / 2, n)
    return np.column_stack([b, np.full(n, y), a + 0.5] if vertical else [a, np.full(n, y), b + 0.5])


def test_grasp_frame_bar_handle():
    pts = _bar()
    T = grasp_frame(pts, (0.0, -1.0, 0.0))
    assert is_rigid(T, tol=1e-9)
    np.testing.assert_allclose(T[:3, 3], pts.mean(0), atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0])
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=0.02)  # along the bar, +X (largest component positive)
    Tv = grasp_frame(_bar(vertical=True), (0.0, -1.0, 0.0))
    np.testing.assert_allclose(Tv[:3, 0], [0, 0, 1], atol=0.02)  # a vertical bar: x = +Z
    np.testing.assert_allclose(Tv[:3, 1], np.cross(Tv[:3, 2], Tv[:3, 0]), atol=1e-12)


def test_grasp_frame_sign_does_not_depend_on_point_order_or_mirroring():
    pts = _bar(seed=3)
    T = grasp_frame(pts, (0.0, -1.0, 0.0))
    np.testing.assert_allclose(grasp_frame(pts[::-1], (0.0, -1.0, 0.0)), T, atol=1e-12)
    mirrored = pts.copy()
    mirrored[:, 0] = -mirrored[:, 0]  # the same bar mirrored in x: the SVD could return -x
    assert grasp_frame(mirrored, (0.0, -1.0, 0.0))[0, 0] > 0.98
    # a diagonal bar: the largest component decides; equal ones: the first wins
    diag = np.column_stack([np.linspace(-0.1, 0.1, 50), np.full(50, -0.3), np.linspace(0.1, -0.1, 50) * 0.9])
    x = grasp_frame(diag, (0.0, -1.0, 0.0))[:3, 0]
    assert x[0] > 0 and x[2] < 0


def test_grasp_frame_round_and_degenerate_regions_take_the_reference_axis():
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    disc = np.column_stack([0.02 * np.cos(ang), np.full(64, -0.3), 0.5 + 0.02 * np.sin(ang)])  # a knob on the front
    for z, x in (((0, -1.0, 0), (1.0, 0, 0)), ((0, 0, 1.0), (1.0, 0, 0)), ((1.0, 0, 0), (0, 1.0, 0)), ((-1.0, 0, 0), (0, 1.0, 0))):
        e1 = np.cross(z, (0.3, 0.5, 0.7))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(z, e1)  # any basis of the plane: a round knob has no preferred in-plane direction
        knob = 0.02 * (np.outer(np.cos(ang), e1) + np.outer(np.sin(ang), e2)) + (0.1, -0.3, 0.5)
        np.testing.assert_allclose(grasp_frame(knob, z)[:3, 0], x, atol=1e-9)
    # a square button (variances equal) rotated by 30 deg about its normal: still +X
    sq = np.array([[u, -0.3, v] for u in np.linspace(-0.01, 0.01, 5) for v in np.linspace(-0.01, 0.01, 5)])
    R = rotation_about_axis((0, 1.0, 0), np.pi / 6)
    np.testing.assert_allclose(grasp_frame(sq @ R.T, (0, -1.0, 0))[:3, 0], [1, 0, 0], atol=1e-9)
    # slightly elongated (ratio 1.05 < ROUND_RATIO) is round; clearly elongated (1.3) is not
    assert ROUND_RATIO == pytest.approx(1.1)
    for stretch, expect_ref in ((1.05 ** 0.5, True), (1.3 ** 0.5, False)):
        oval = np.column_stack([0.02 * np.cos(ang), np.full(64, -0.3), 0.5 + stretch * 0.02 * np.sin(ang)])
        x = grasp_frame(oval, (0, -1.0, 0))[:3, 0]
        np.testing.assert_allclose(x, [1, 0, 0] if expect_ref else [0, 0, 1], atol=1e-9)
    # one point or one repeated point: the reference axis; unknown normal: identity rotation
    np.testing.assert_allclose(grasp_frame([[0.1, -0.3, 0.5]], (0, -1.0, 0))[:3, 0], [1, 0, 0])
    T = grasp_frame(disc, None)
    np.testing.assert_allclose(T[:3, :3], np.eye(3))
    np.testing.assert_allclose(T[:3, 3], disc.mean(0), atol=1e-12)
    with pytest.raises(ValueError, match="no points"):
        grasp_frame(np.zeros((0, 3)), (0, 0, 1.0))


def _rect_triangles(x0, x1, z0, z1, nx=1, nz=1, y=-0.01):
    """(2 nx nz, 3, 3) triangles of the rectangle [x0, x1] x [z0, z1] at y (a front face)."""
    xs, zs = np.linspace(x0, x1, nx + 1), np.linspace(z0, z1, nz + 1)
    out = []
    for i in range(nx):
        for k in range(nz):
            a, b, c, d = ((xs[i], y, zs[k]), (xs[i + 1], y, zs[k]), (xs[i + 1], y, zs[k + 1]), (xs[i], y, zs[k + 1]))
            out += [(a, b, c), (a, c, d)]
    return np.array(out, dtype=np.float64)


def test_grasp_frame_weights_make_triangle_regions_tessellation_free():
    coarse = _rect_triangles(-0.1, 0.1, -0.015, 0.015)
    uneven = np.concatenate([_rect_triangles(-0.1, 0.0, -0.015, 0.015, 10, 3), _rect_triangles(0.0, 0.1, -0.015, 0.015)])
    normal = (0.0, -1.0, 0.0)
    T_coarse = grasp_frame(*_samples(coarse, normal))
    np.testing.assert_allclose(grasp_frame(*_samples(uneven, normal)), T_coarse, atol=1e-12)
    np.testing.assert_allclose(T_coarse[:3, 3], [0, -0.01, 0], atol=1e-15)
    np.testing.assert_allclose(T_coarse[:3, :3], np.column_stack([[1, 0, 0], [0, 0, 1], [0, -1, 0]]), atol=1e-12)
    # without the area weights the densely meshed half would pull the origin towards it
    points, _, _ = _samples(uneven, normal)
    assert grasp_frame(points, normal)[0, 3] < -0.02


def _samples(triangles, normal):
    points, weights = triangle_samples(triangles)
    return points, normal, weights


def test_outward_normal_points_away_from_the_centre():
    pts = _bar()
    np.testing.assert_allclose(outward_normal(pts, np.zeros(3)), [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(outward_normal(pts, np.array([0, -1.0, 0])), [0, 1, 0], atol=1e-9)
    assert outward_normal(pts[:2], np.zeros(3)) is None  # too few points
    assert outward_normal(np.outer(np.linspace(0, 1, 10), [1.0, 2, 3]), np.zeros(3)) is None  # collinear
    # the decoder's FIE frame: the shared rule with z from the voxels
    T = grasp_frame(pts, outward_normal(pts, np.zeros(3)))
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=0.02)
