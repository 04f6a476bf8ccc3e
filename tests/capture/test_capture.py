"""Virtual capture: rendering geometry, noise-model statistics, trajectory, determinism, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from funart.capture import (
    NOISELESS,
    CaptureConfig,
    DepthNoiseConfig,
    SceneRenderer,
    TrajectoryConfig,
    apply_depth_noise,
    capture_sequence,
    capture_to_disk,
    depth_edges,
    jitter_pose,
    look_at,
    true_poses,
    walkthrough_trajectory,
)
from funart.capture.demo import box_room_scene
from funart.cli import main
from funart.datasets.rgbd import CameraIntrinsics, read_sequence
from funart.errors import ConfigError
from funart.scene import ArticulatedObject, Room, SceneGraph, save_scene
from funart.manifest import MANIFEST_NAME

SMALL = dict(frames=12, width=64, height=48)


@pytest.fixture(scope="module")
def scene() -> SceneGraph:
    return box_room_scene(3)


def test_look_at_is_an_opencv_camera():
    T = look_at(np.array([1.0, 1.0, 1.5]), np.array([0.0, 1.0, 0.0]))  # looking north
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=1e-12)  # x right = east
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # y down
    np.testing.assert_allclose(T[:3, 2], [0, 1, 0], atol=1e-12)  # z forward
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)


def test_render_depth_and_ids_match_the_geometry():
    box = trimesh.creation.box(extents=(0.4, 0.4, 0.4), transform=trimesh.transformations.translation_matrix((0, 0, 0.2)))
    obj = ArticulatedObject("crate", "box", base_mesh=box, T_world_obj=np.eye(4) @ np.diag([1.0, 1, 1, 1]))
    obj.T_world_obj[:3, 3] = (1.5, 1.5, 0.0)
    scene = SceneGraph("one", [obj], room=Room(3.0, 3.0, 2.5))
    intr = CameraIntrinsics.from_fov(41, 31, 60.0)
    # camera at (1.5, 0.5, 0.2) looking north at the crate's front face (y = 1.3)
    T = look_at(np.array([1.5, 0.5, 0.2]), np.array([0.0, 1.0, 0.0]))
    view = SceneRenderer(scene).cast(T, intr)
    assert view.depth_m[15, 20] == pytest.approx(0.8, abs=1e-5)
    assert view.instance[15, 20] == 1
    assert view.cos_incidence[15, 20] == pytest.approx(1.0, abs=1e-5)
    # the corner pixel sees the room (instance 0) farther away: the north wall is at y = 3
    assert view.instance[0, 0] == 0 and view.depth_m[0, 0] > 0.8
    # every hit is a point of the scene: depth along the optical axis reproduces the hit point
    rays = intr.pixel_rays() * view.depth_m[..., None]
    np.testing.assert_allclose(rays @ T[:3, :3].T + T[:3, 3], view.hit_world, atol=1e-4)


def test_noise_statistics_follow_the_model():
    cfg = DepthNoiseConfig(random_dropout_prob=0.0)
    rng = np.random.default_rng(1)
    z = 2.0
    clean = np.full((200, 200), z)
    noisy = apply_depth_noise(clean, np.ones_like(clean), cfg, rng)
    valid = noisy > 0
    inner = valid[1:-1, 1:-1]
    assert inner.mean() > 0.99  # a flat frontal wall keeps its returns
    err = noisy[valid] - z
    assert abs(err.mean()) < 3 * cfg.sigma_m(z) / np.sqrt(valid.sum())
    assert err.std() == pytest.approx(float(cfg.sigma_m(z)), rel=0.05)  # 1.2 mm + 1.9 mm * 4 = 8.8 mm
    # sigma grows quadratically with depth
    near = apply_depth_noise(np.full((200, 200), 1.0), np.ones((200, 200)), cfg, rng)
    assert near[near > 0].std() == pytest.approx(float(cfg.sigma_m(1.0)), rel=0.05)


def test_noise_drops_grazing_edges_and_far_returns():
    cfg = DepthNoiseConfig(random_dropout_prob=0.0, sigma_base_m=0.0, sigma_quad_per_m=0.0)
    rng = np.random.default_rng(2)
    d = np.full((50, 50), 1.5)
    cos = np.full((50, 50), np.cos(np.radians(85.0)))  # beyond grazing_full_deg: all lost
    assert (apply_depth_noise(d, cos, cfg, rng) == 0).all()
    cos = np.full((50, 50), np.cos(np.radians(76.0)))  # half way through the ramp: about half lost
    kept = (apply_depth_noise(d, cos, cfg, rng) > 0)[1:-1, 1:-1].mean()
    assert 0.4 < kept < 0.6
    far = np.full((10, 10), cfg.max_range_m + 0.5)
    assert (apply_depth_noise(far, np.ones((10, 10)), cfg, rng) == 0).all()
    # a step edge: both sides of the jump are edge pixels, mostly dropped
    step = np.full((20, 20), 1.0)
    step[:, 10:] = 3.0
    edges = depth_edges(step, cfg.edge_jump_rel)
    assert edges[:, 9].all() and edges[:, 10].all() and not edges[:, :9].any() and not edges[:, 11:].any()
    out = apply_depth_noise(step, np.ones_like(step), cfg, rng)
    assert (out[:, 9:11] == 0).mean() == pytest.approx(cfg.edge_dropout_prob, abs=0.15)


def test_pose_jitter_statistics():
    cfg = DepthNoiseConfig(pose_jitter_rot_deg=0.5, pose_jitter_trans_m=0.01)
    rng = np.random.default_rng(3)
    T0 = look_at(np.array([1.0, 2.0, 1.5]), np.array([1.0, 0.0, 0.0]))
    d = np.stack([np.linalg.inv(T0) @ jitter_pose(T0, cfg, rng) for _ in range(2000)])
    assert d[:, :3, 3].std() == pytest.approx(0.01, rel=0.1)
    angles = np.degrees(np.arccos(np.clip((np.trace(d[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(0.5 * np.sqrt(3), rel=0.1)  # |omega| of a 3D Gaussian
    assert np.allclose(jitter_pose(T0, NOISELESS, rng), T0)


def test_trajectory_is_a_plausible_walk(scene):
    cfg = TrajectoryConfig()
    poses = walkthrough_trajectory(scene, 60, cfg, np.random.default_rng(0))
    eye = poses[:, :3, 3]
    assert poses.shape == (60, 4, 4)
    assert (eye[:, 2] >= cfg.height_min_m - 1e-9).all() and (eye[:, 2] <= cfg.height_max_m + 1e-9).all()
    room = scene.room
    assert (eye[:, 0] > 0.3).all() and (eye[:, 0] < room.size_x_m - 0.3).all()
    assert (eye[:, 1] > 0.3).all() and (eye[:, 1] < room.size_y_m - 0.3).all()
    steps = np.linalg.norm(np.diff(eye, axis=0), axis=1)
    assert steps.max() < 4 * np.median(steps)  # smooth: no jumps
    fwd = poses[:, :3, 2]
    turn = np.degrees(np.arccos(np.clip(np.sum(fwd[1:] * fwd[:-1], axis=1), -1, 1)))
    assert np.median(turn) < 15.0
    for T in poses:  # rotation matrices stay proper
        assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
    with pytest.raises(ConfigError):
        TrajectoryConfig(height_min_m=1.8, height_max_m=1.2)


def test_every_object_is_seen_from_several_viewpoints(scene):
    seq = capture_sequence(scene, CaptureConfig(seed=4, **SMALL))
    seen = {k: [] for k in seq.instance_names}
    for frame in seq:
        for k in seen:
            if np.sum(frame.instance == k) >= 20:
                seen[k].append(frame.T_world_cam[:3, 3])
    for k, eyes in seen.items():
        assert len(eyes) >= 3, f"object {seq.instance_names[k]} seen in {len(eyes)} frames"
        spread = np.linalg.norm(np.ptp(np.array(eyes), axis=0))
        assert spread > 0.2  # different viewpoints, not one spot


def test_capture_is_deterministic(scene, tmp_path):
    cfg = CaptureConfig(seed=7, **SMALL)
    capture_to_disk(scene, tmp_path / "a", cfg)
    capture_to_disk(scene, tmp_path / "b", cfg)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file() and p.name != MANIFEST_NAME)
    assert len(files) == 1 + 4 * cfg.frames
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    # a single frame re-renders alone to the same result
    seq = capture_sequence(scene, cfg)
    back = read_sequence(tmp_path / "a")
    np.testing.assert_allclose(back.frame(5).depth_m, seq.frame(5).depth_m, atol=0.5e-3 + 1e-6)
    other = capture_sequence(scene, CaptureConfig(seed=8, **SMALL))
    assert not np.allclose(other.poses, seq.poses)


def test_written_pose_differs_from_the_rendering_pose(scene):
    cfg = CaptureConfig(seed=1, **SMALL)
    seq = capture_sequence(scene, cfg)
    truth = true_poses(scene, cfg)
    dt = np.linalg.norm(seq.poses[:, :3, 3] - truth[:, :3, 3], axis=1)
    assert 0 < np.median(dt) < 0.01
    clean = capture_sequence(scene, CaptureConfig(seed=1, noise=None, **SMALL))
    np.testing.assert_allclose(clean.poses, truth)
    f = clean.frame(0)
    assert f.color.shape == (48, 64, 3) and f.instance.dtype == np.uint16 and f.depth_m.dtype == np.float32


def test_capture_cli(scene, tmp_path):
    save_scene(scene, tmp_path / "scene")
    rc = main(["capture", str(tmp_path / "scene"), "--out", str(tmp_path / "seq"), "--frames", "3", "--width", "32", "--height", "24", "--seed", "2", "--no-noise"])
    assert rc == 0
    seq = read_sequence(tmp_path / "seq")
    assert len(seq) == 3 and seq.intrinsics.width == 32 and seq.has_instance
    meta = json.loads((tmp_path / "seq" / "sequence.json").read_text())
    assert meta["instances"] == {"1": "cabinet_0", "2": "table_0", "3": "crate_0"}
    assert meta["source"]["config"]["noise"] is None
    with pytest.raises(SystemExit):  # argparse refuses a missing scene folder
        main(["capture", str(tmp_path / "nope"), "--out", str(tmp_path / "x")])
    (tmp_path / "bad").mkdir()
    assert main(["capture", str(tmp_path / "bad"), "--out", str(tmp_path / "x")]) == 2  # FunArtError -> exit 2


def test_trajectory_follows_a_room_away_from_the_origin():
    try:
        room = Room(3.0, 3.0, 2.5, origin_m=(10.0, -4.0, 1.0))
    except TypeError:
        pytest.skip("Room has no origin_m in this checkout")
    poses = walkthrough_trajectory(SceneGraph("off", [], room=room), 20, TrajectoryConfig(), np.random.default_rng(0))
    eye = poses[:, :3, 3]
    assert (eye[:, 0] > 10.3).all() and (eye[:, 0] < 12.7).all() and (eye[:, 1] > -3.7).all() and (eye[:, 1] < -1.3).all()
    assert (eye[:, 2] >= 2.3 - 1e-9).all() and (eye[:, 2] <= 2.7 + 1e-9).all()


def test_without_a_room_the_camera_orbits_the_objects():
    scene = box_room_scene(2)
    bare = SceneGraph("bare", scene.objects, room=None)
    seq = capture_sequence(bare, CaptureConfig(frames=10, width=48, height=36, seed=0, noise=None))
    centre = np.mean([o.T_world_obj[:3, 3] for o in bare.objects], axis=0)
    eye = seq.poses[:, :3, 3]
    assert (np.linalg.norm(eye[:, :2] - centre[:2], axis=1) > 0.8).all()
    visible = {k: sum(int((f.instance == k).sum() > 10) for f in seq) for k in (1, 2)}
    assert all(v >= 2 for v in visible.values()), visible
