"""The instance TSDF on analytic inputs: signed distance, observation mask, label voting, I/O."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.capture import DepthNoiseConfig, SceneRenderer, apply_depth_noise, look_at
from funart.datasets.rgbd import CameraIntrinsics
from funart.errors import ConfigError, InputError
from funart.geometry import rotation_about_axis
from funart.mapping import InstanceTSDF, TSDFConfig, load_map, save_map
from funart.mapping.keys import pack_coords, unpack_keys
from funart.scene import ArticulatedObject, SceneGraph

VOXEL = 0.02
INTR = CameraIntrinsics.from_fov(64, 48, 60.0)


def floor_depth(T: np.ndarray, intr: CameraIntrinsics = INTR) -> np.ndarray:
    """(H, W) depth of the plane z = 0 seen from T_world_cam (0 where the ray misses it)."""
    dirs = intr.pixel_rays() @ T[:3, :3].T
    t = -T[2, 3] / np.where(np.abs(dirs[..., 2]) > 1e-9, dirs[..., 2], np.nan)
    return np.where(np.isfinite(t) & (t > 0), t, 0.0).astype(np.float32)


def floor_views() -> list[np.ndarray]:
    """Cameras 1 m above the floor looking down, straight and tilted by up to 10 degrees."""
    poses = []
    for k, (x, y) in enumerate([(0, 0), (0.1, 0), (0, 0.1), (-0.1, -0.05)]):
        T = look_at(np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]))
        if k:
            tilt = rotation_about_axis((np.cos(k), np.sin(k), 0.0), np.radians(10.0))
            T[:3, :3] = tilt @ T[:3, :3]
        poses.append(T)
    return poses


def floor_map(labels_per_view=None, **cfg) -> InstanceTSDF:
    m = InstanceTSDF(TSDFConfig(voxel_size_m=VOXEL, **cfg))
    for i, T in enumerate(floor_views()):
        lab = None if labels_per_view is None else labels_per_view[i]
        m.integrate(floor_depth(T), T, INTR, lab)
    return m


def labelled_floor_map(label_of) -> InstanceTSDF:
    """A floor map whose views are labelled by ``label_of``: (H, W, 3) world points of the floor -> uint16 labels."""
    labels = []
    for T in floor_views():
        depth = floor_depth(T)
        labels.append(label_of(INTR.pixel_rays() * depth[..., None] @ T[:3, :3].T + T[:3, 3]))
    return floor_map(labels)


def test_pack_round_trip():
    c = np.array([[0, 0, 0], [-5, 7, -(1 << 20)], [(1 << 20) - 1, -1, 3]])
    np.testing.assert_array_equal(unpack_keys(pack_coords(c)), c)
    keys = pack_coords(c)
    assert np.all(np.argsort(keys) == np.lexsort((c[:, 2], c[:, 1], c[:, 0])))


def test_plane_tsdf_is_the_signed_distance():
    m = floor_map()
    assert m.truncation_m == pytest.approx(4 * VOXEL) and m.voxel_size_m == VOXEL
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.15, 0.15, (300, 2))
    # behind the surface only down to -(truncation - 1 voxel): the 8 corners must be observed
    h = rng.uniform(-0.5, 0.8, 300) * m.truncation_m
    tsdf, observed = m.sample(np.column_stack([xy, h]))
    assert tsdf.dtype == np.float32 and observed.dtype == bool and tsdf.shape == (300,)
    assert observed.all()
    # projective distance of views tilted <= 10 degrees: within 2% (1 / cos 10deg) of the true one
    np.testing.assert_allclose(tsdf, h, rtol=0.03, atol=1e-3)
    # free space far above is clamped to +truncation
    far, obs = m.sample(np.array([[0.0, 0.0, 0.11]]))  # inside the allocated blocks (0..0.14 m)
    assert obs[0] and far[0] == pytest.approx(m.truncation_m, rel=1e-5)


def test_unobserved_space_is_not_observed():
    m = floor_map()
    pts = np.array(
        [
            [0.0, 0.0, -0.2],  # far behind the surface: never integrated
            [0.0, 0.0, -m.truncation_m - 2 * VOXEL],
            [5.0, 5.0, 0.0],  # outside every view
            [0.0, 0.0, 1.5],  # above the cameras
        ]
    )
    tsdf, observed = m.sample(pts)
    assert not observed.any()
    assert np.all(tsdf == np.float32(m.truncation_m))
    empty = InstanceTSDF(TSDFConfig(voxel_size_m=VOXEL))
    assert not empty.sample(np.zeros((3, 3)))[1].any() and len(empty.instance_ids()) == 0
    with pytest.raises(InputError):
        m.sample(np.array([[np.nan, 0, 0]]))


def test_box_seen_from_a_few_views():
    box = trimesh.creation.box(extents=(0.4, 0.4, 0.4), transform=trimesh.transformations.translation_matrix((0, 0, 0.2)))
    scene = SceneGraph("b", [ArticulatedObject("crate", "box", base_mesh=box)])
    renderer = SceneRenderer(scene)
    m = InstanceTSDF(TSDFConfig(voxel_size_m=VOXEL))
    # a sensor without noise that, like a real one, loses grazing returns (> 72-80 degrees)
    sensor = DepthNoiseConfig(sigma_base_m=0.0, sigma_quad_per_m=0.0, edge_dropout_prob=0.0, random_dropout_prob=0.0)
    rng = np.random.default_rng(0)
    for yaw in np.radians([0, 30, 75, 120, 200, 290]):
        eye = np.array([1.2 * np.cos(yaw), 1.2 * np.sin(yaw), 0.9])
        T = look_at(eye, np.array([0.0, 0.0, 0.2]) - eye)
        view = renderer.cast(T, INTR)
        m.integrate(apply_depth_noise(view.depth_m, view.cos_incidence, sensor, rng), T, INTR, view.instance)
    # points in front of the side faces (not near edges): tsdf ~ distance to the face
    rng = np.random.default_rng(1)
    n = 200
    s = rng.uniform(-0.12, 0.12, n)
    z = rng.uniform(0.08, 0.32, n)
    d = rng.uniform(-0.4, 0.8, n) * m.truncation_m
    pts = np.column_stack([0.2 + d, s, z])  # the +x face
    tsdf, observed = m.sample(pts)
    assert observed.mean() > 0.95
    t, dd = tsdf[observed], d[observed]
    # projective distances: exact at the surface, larger than the Euclidean one away from it
    # (by up to 1 / cos of the viewing angle), never of the wrong sign
    near = np.abs(dd) < VOXEL
    assert np.median(np.abs(t[near] - dd[near])) < 0.25 * VOXEL
    far = np.abs(dd) > 0.5 * VOXEL
    assert np.all(np.sign(t[far]) == np.sign(dd[far]))
    assert np.all(np.abs(t[far]) > np.abs(dd[far]) - 0.3 * VOXEL)
    # the zero level set lies on the box: surface points of instance 1 near its faces
    assert list(m.instance_ids()) == [1]
    surf = m.surface_points(1)
    dist = np.abs(trimesh.proximity.signed_distance(box, surf))
    assert len(surf) > 500 and np.median(dist) < 0.1 * VOXEL and np.percentile(dist, 75) < 0.25 * VOXEL


def test_label_voting_takes_the_mode():
    shape = INTR.shape
    m = InstanceTSDF(TSDFConfig(voxel_size_m=VOXEL))
    T = floor_views()[0]
    for k in (5, 7, 5, 5):  # every voxel sees all four frames
        m.integrate(floor_depth(T), T, INTR, np.full(shape, k, np.uint16))
    assert list(m.instance_ids()) == [5]
    cr = m.crossings()
    assert (cr.labels == 5).all() and np.allclose(cr.points[:, 2], 0.0, atol=1e-3)
    L, C = m.label_votes_at(cr.voxels[:10])
    assert set(L[0][C[0] > 0].tolist()) == {5, 7}
    # more labels than slots (Space-Saving still finds a clear majority)
    many = [np.full(shape, k, np.uint16) for k in (1, 2, 1, 3, 1, 4, 1)]
    m2 = InstanceTSDF(TSDFConfig(voxel_size_m=VOXEL, label_slots=2))
    for lab in many:
        m2.integrate(floor_depth(T), T, INTR, lab)
    assert list(m2.instance_ids()) == [1]


def test_label_voting_splits_instances_and_background():
    def label_of(pts):
        lab = np.where(pts[..., 0] < 0, 2, 9).astype(np.uint16)
        lab[pts[..., 1] > 0.2] = 0  # background beyond y = 0.2
        return lab

    m = labelled_floor_map(label_of)
    assert list(m.instance_ids()) == [2, 9]
    p2, p9 = m.surface_points(2), m.surface_points(9)
    assert (p2[:, 0] < VOXEL).all() and (p9[:, 0] > -VOXEL).all()
    assert (p2[:, 1] < 0.2 + VOXEL).all()
    assert len(m.surface_points(123)) == 0


def test_small_components_are_removed():
    def label_of(pts):
        lab = np.where(np.abs(pts[..., 0]) < 0.2, 4, 0).astype(np.uint16)
        lab[np.hypot(pts[..., 0] - 0.35, pts[..., 1] - 0.0) < 0.03] = 4  # a splinter 15 cm away
        return lab

    m = labelled_floor_map(label_of)
    pts = m.surface_points(4)
    assert len(pts) > 100 and (np.abs(pts[:, 0]) < 0.2 + VOXEL).all()
    assert (m.crossings().labels == 4).sum() > len(pts)  # the splinter was there before cleaning


def test_save_load_round_trip(tmp_path):
    labels = [np.full(INTR.shape, 3, np.uint16)] * 4
    m = floor_map(labels)
    save_map(m, tmp_path / "a")
    save_map(m, tmp_path / "b")
    for name in ("map.json", "voxels.npz"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    back = load_map(tmp_path / "a")
    pts = np.random.default_rng(2).uniform(-0.2, 0.2, (500, 3))
    for a, b in zip(m.sample(pts), back.sample(pts)):
        np.testing.assert_array_equal(a, b)
    assert list(back.instance_ids()) == [3] and back.frames_integrated == 4
    np.testing.assert_array_equal(back.surface_points(3), m.surface_points(3))
    # keep integrating a loaded map
    T = floor_views()[0]
    assert back.integrate(floor_depth(T), T, INTR, labels[0]) > 0
    with pytest.raises(InputError, match="map.json: missing"):
        load_map(tmp_path / "nothing")


def test_config_and_input_validation():
    with pytest.raises(ConfigError):
        TSDFConfig(voxel_size_m=0.0)
    with pytest.raises(ConfigError):
        TSDFConfig(block_voxels=5)
    m = InstanceTSDF(TSDFConfig(voxel_size_m=VOXEL))
    with pytest.raises(InputError, match="depth shape"):
        m.integrate(np.zeros((10, 10), np.float32), np.eye(4), INTR)
    assert m.integrate(np.zeros(INTR.shape, np.float32), np.eye(4), INTR) == 0


def test_dense_and_sorted_key_lookups_agree(monkeypatch):
    m = floor_map([np.full(INTR.shape, 3, np.uint16)] * 4)
    rng = np.random.default_rng(5)
    vox = rng.integers(-40, 40, (5000, 3))
    pts = rng.uniform(-0.3, 0.3, (2000, 3))
    dense = m.lookup(vox)
    ref = m.sample(pts)
    assert m._dense_index() is not None and (dense >= 0).any() and (dense < 0).any()
    monkeypatch.setattr(InstanceTSDF, "_DENSE_MAX_CELLS", 0)
    m._cache.clear()
    assert m._dense_index() is None
    np.testing.assert_array_equal(m.lookup(vox), dense)
    for a, b in zip(m.sample(pts), ref):
        np.testing.assert_array_equal(a, b)
