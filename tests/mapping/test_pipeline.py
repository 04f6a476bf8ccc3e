"""Capture -> map -> objects on a small library scene: every object recovered, surfaces accurate."""

from __future__ import annotations

import json

import numpy as np
import pytest

from funart.capture import CaptureConfig, capture_sequence, capture_to_disk
from funart.capture.demo import box_room_scene
from funart.cli import main
from funart.datasets.rgbd import RGBDSequence, read_sequence
from funart.mapping import MaskSegmenter, TSDFConfig, build_map, extract_objects, load_map
from funart.mapping.evaluate import closest_gt, instance_overlap

VOXEL = 0.02


@pytest.fixture(scope="module")
def captured():
    scene = box_room_scene(3)
    seq = capture_sequence(scene, CaptureConfig(frames=20, width=96, height=72, seed=0))
    mem = RGBDSequence.from_frames(seq.intrinsics, list(seq), seq.instance_names, seq.source)
    tsdf, stats = build_map(mem, MaskSegmenter(), TSDFConfig(voxel_size_m=VOXEL))
    return scene, mem, tsdf, stats


def _visible_frames(seq: RGBDSequence, instance: int, min_pixels: int = 20) -> int:
    return sum(int(np.sum(f.instance == instance) >= min_pixels) for f in seq)


def test_every_visible_object_gets_an_instance(captured):
    scene, seq, tsdf, _ = captured
    matches = instance_overlap(tsdf, scene)
    for m in matches:
        if _visible_frames(seq, m.gt_instance) >= 3:
            assert m.instance_id == m.gt_instance and m.iou > 0.8, m
    assert len(tsdf.instance_ids()) == len(scene.objects)


def test_zero_level_set_is_close_to_the_true_surface(captured):
    scene, _, tsdf, _ = captured
    pts = tsdf.crossings().points
    dist, _ = closest_gt(scene, pts)
    # default sensor noise (sigma 1.2 mm + 1.9 mm/m^2 z^2) and pose jitter, 2 cm voxels
    assert np.median(dist) < 0.25 * VOXEL
    for i in tsdf.instance_ids():
        d, gid = closest_gt(scene, tsdf.surface_points(int(i)))
        assert np.median(d) < 0.25 * VOXEL
        assert np.mean(gid == i) > 0.9  # an instance's surface lies on its own object


def test_extracted_objects(captured):
    scene, seq, tsdf, _ = captured
    objects = extract_objects(tsdf)
    assert [o.instance_id for o in objects] == [1, 2, 3]
    for o in objects:
        obj = scene.objects[o.instance_id - 1]
        assert o.gt_name == obj.name
        assert o.frames_seen >= 3 and o.frames_seen <= len(seq)
        canon = o.canonical_points()
        assert canon.min() >= -0.5 - 1e-9 and canon.max() <= 0.5 + 1e-9
        np.testing.assert_allclose(o.canonicalization.inverse(canon), o.points_world, atol=1e-9)
        # the bbox of what was seen lies inside the true bbox (a voxel of slack)
        true = obj.bounds() + obj.T_world_obj[:3, 3]  # objects here are only rotated about z
        lo, hi = o.bbox_world
        assert np.all(lo[2] >= true[0, 2] - VOXEL) and np.all(hi[2] <= true[1, 2] + VOXEL)
    assert extract_objects(tsdf, min_frames_seen=len(seq) + 1) == []


def test_capture_and_map_cli(tmp_path):
    scene = box_room_scene(2)
    capture_to_disk(scene, tmp_path / "seq", CaptureConfig(frames=8, width=48, height=36, seed=1))
    assert read_sequence(tmp_path / "seq").has_instance
    rc = main(["map", str(tmp_path / "seq"), "--out", str(tmp_path / "map"), "--voxel-size", "0.03", "--segmenter", "masks"])
    assert rc == 0
    tsdf = load_map(tmp_path / "map")
    assert tsdf.voxel_size_m == pytest.approx(0.03) and tsdf.frames_integrated == 8
    summary = json.loads((tmp_path / "map" / "objects.json").read_text())
    names = [o["gt_name"] for o in summary["objects"]]
    assert set(names) <= {"cabinet_0", "table_0"} and len(names) >= 1
    with np.load(tmp_path / "map" / "objects.npz") as pts:
        assert set(pts.files) == {f"instance_{o['instance_id']}" for o in summary["objects"]}
    assert tsdf.source["segmenter"] == "masks"
    with pytest.raises(SystemExit) as exc:  # a usage error, before the sequence is read
        main(["map", str(tmp_path / "seq"), "--out", str(tmp_path / "map2"), "--voxel-size", "-1"])
    assert exc.value.code == 2


def test_library_objects_are_recovered():
    pytest.importorskip("funart.procgen")
    from funart.capture.demo import library_room_scene

    scene = library_room_scene(1, categories=("base_cabinet", "nightstand"))
    seq = capture_sequence(scene, CaptureConfig(frames=12, width=80, height=60, seed=2))
    tsdf, _ = build_map(seq, MaskSegmenter(), TSDFConfig(voxel_size_m=VOXEL))
    matches = instance_overlap(tsdf, scene)
    assert all(m.instance_id == m.gt_instance and m.iou > 0.8 for m in matches), matches
    d, _ = closest_gt(scene, np.concatenate([tsdf.surface_points(int(i)) for i in tsdf.instance_ids()]))
    assert np.median(d) < 0.25 * VOXEL
