"""Capture a tiny scene -> instance TSDF map -> extracted objects -> O-Voxel (direct route) -> labels."""

from __future__ import annotations

import numpy as np
import pytest

from funart.capture import CaptureConfig, capture_sequence
from funart.capture.demo import box_room_scene
from funart.datasets.rgbd import RGBDSequence
from funart.mapping import MaskSegmenter, TSDFConfig, build_map, extract_objects
from funart.mapping.evaluate import closest_gt
from funart.ovoxel import TSDFToOVoxelConfig, ovoxel_to_mesh, transfer_labels, tsdf_to_ovoxel

TSDF_VOXEL = 0.02


@pytest.fixture(scope="module")
def mapped():
    scene = box_room_scene(2)  # a cabinet with a door and handle against a wall, a free table
    seq = capture_sequence(scene, CaptureConfig(frames=16, width=96, height=72, seed=0))
    mem = RGBDSequence.from_frames(seq.intrinsics, list(seq), seq.instance_names, seq.source)
    tsdf, _ = build_map(mem, MaskSegmenter(), TSDFConfig(voxel_size_m=TSDF_VOXEL))
    return scene, tsdf, extract_objects(tsdf)


def test_reconstructed_objects_to_ovoxel(mapped):
    scene, tsdf, objects = mapped
    assert {o.gt_name for o in objects} == {"cabinet_0", "table_0"}
    for o in objects:
        ov = tsdf_to_ovoxel(tsdf, o.points_world, o.canonicalization, TSDFToOVoxelConfig(resolution=64))
        assert len(ov) > 1000
        dist, gid = closest_gt(scene, ov.positions_metric())
        # the seed's claim: dual vertices within half a TSDF voxel of the true surface (median)
        assert np.median(dist) < 0.5 * TSDF_VOXEL
        assert np.mean(gid == o.instance_id) > 0.85  # on its own object (a little floor/wall nearby)
        mesh = ovoxel_to_mesh(ov)
        assert len(mesh.faces) > 0 and mesh.is_winding_consistent


def test_labels_on_a_reconstructed_object(mapped):
    scene, tsdf, objects = mapped
    o = next(o for o in objects if o.gt_name == "cabinet_0")
    obj = next(g for g in scene.objects if g.name == "cabinet_0")
    ov = tsdf_to_ovoxel(tsdf, o.points_world, o.canonicalization, TSDFToOVoxelConfig(resolution=64))
    labels = transfer_labels(ov, obj, max_distance_m=TSDF_VOXEL, T_frame_obj=obj.T_world_obj)
    assert np.mean(labels.part >= 0) > 0.85
    assert np.sum(labels.part == 1) > 100  # the door
    assert np.sum(labels.fie == 0) > 5  # the handle
