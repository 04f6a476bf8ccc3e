"""Segmenters behind one interface: GT masks and the class-agnostic geometric segmenter."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.capture import CaptureConfig, capture_sequence
from funart.datasets.rgbd import RGBDSequence
from funart.errors import ConfigError, InputError
from funart.geometry import make_transform
from funart.mapping import (
    GeometricSegmenter,
    GeometricSegmenterConfig,
    InstanceSegmenter,
    MaskSegmenter,
    TSDFConfig,
    build_map,
    make_segmenter,
)
from funart.mapping.segment import SEGMENTER_CHOICES
from funart.mapping.evaluate import instance_overlap
from funart.scene import ArticulatedObject, Room, SceneGraph


def two_boxes_scene() -> SceneGraph:
    def crate(name, x, y, size):
        mesh = trimesh.creation.box(extents=size, transform=trimesh.transformations.translation_matrix((0, 0, size[2] / 2)))
        return ArticulatedObject(name, "box", base_mesh=mesh, T_world_obj=make_transform(translation=(x, y, 0.0)))

    return SceneGraph("two_boxes", [crate("box_a", 1.0, 1.5, (0.4, 0.4, 0.45)), crate("box_b", 1.9, 1.4, (0.5, 0.35, 0.3))], room=Room(2.9, 2.9, 2.4))


@pytest.fixture(scope="module")
def two_boxes_sequence():
    scene = two_boxes_scene()
    seq = capture_sequence(scene, CaptureConfig(frames=16, width=64, height=48, seed=3))
    frames = list(seq)  # render once, reuse for both segmenters
    return scene, RGBDSequence.from_frames(seq.intrinsics, frames, seq.instance_names, seq.source)


def test_geometric_segmenter_separates_two_boxes_on_a_floor(two_boxes_sequence):
    scene, seq = two_boxes_sequence
    seg = GeometricSegmenter()
    assert isinstance(seg, InstanceSegmenter) and seg.frame_labels(seq.frame(0)) is None
    tsdf, _ = build_map(seq, seg, TSDFConfig(voxel_size_m=0.02))
    # the floor and the walls the camera saw were found as bounding planes
    normals = np.array([p.normal for p in seg.planes])
    assert np.any(normals[:, 2] > 0.99), "no floor plane"
    assert len(seg.planes) >= 2
    matches = instance_overlap(tsdf, scene)
    assert [m.gt_name for m in matches] == ["box_a", "box_b"]
    assert all(m.instance_id is not None and m.iou > 0.7 for m in matches), matches
    assert matches[0].instance_id != matches[1].instance_id
    assert len(tsdf.instance_ids()) == 2
    # the instances know which GT objects they are (from the capture's masks) and how often seen
    names = {tsdf.instance_meta[int(i)].gt_name for i in tsdf.instance_ids()}
    assert names == {"box_a", "box_b"}
    assert all(tsdf.instance_meta[int(i)].frames_seen >= 3 for i in tsdf.instance_ids())


def test_mask_segmenter_uses_the_sequence_masks(two_boxes_sequence):
    scene, seq = two_boxes_sequence
    tsdf, _ = build_map(seq, make_segmenter("masks"), TSDFConfig(voxel_size_m=0.02))
    assert list(tsdf.instance_ids()) == [1, 2]
    assert tsdf.instance_meta[1].gt_name == "box_a" and tsdf.instance_meta[2].gt_name == "box_b"
    assert all(m.iou > 0.8 for m in instance_overlap(tsdf, scene))


def test_make_segmenter_names():
    assert isinstance(make_segmenter("auto", has_masks=True), MaskSegmenter)
    assert isinstance(make_segmenter("auto", has_masks=False), GeometricSegmenter)
    assert isinstance(make_segmenter("masks"), MaskSegmenter) and make_segmenter("masks").name == "masks"
    assert isinstance(make_segmenter("geometric", has_masks=True), GeometricSegmenter)
    assert SEGMENTER_CHOICES == ("auto", "masks", "geometric")


def test_segmenter_errors(two_boxes_sequence):
    _, seq = two_boxes_sequence
    f = seq.frame(0)
    no_mask = RGBDSequence.from_frames(seq.intrinsics, [type(f)(f.index, f.name, f.color, f.depth_m, f.T_world_cam, None)])
    with pytest.raises(InputError, match="no instance mask"):
        MaskSegmenter().frame_labels(no_mask.frame(0))
    with pytest.raises(ConfigError, match="segmenter 'learned'"):
        make_segmenter("learned")
    with pytest.raises(ConfigError, match="segmenter 'gt'.*auto, masks, geometric"):
        make_segmenter("gt")  # the old name of 'masks' is gone
    with pytest.raises(InputError, match="seqdir: --segmenter masks, but the sequence has no instance/ masks"):
        make_segmenter("masks", has_masks=False, source="seqdir")
    with pytest.raises(ConfigError, match="'auto' needs has_masks"):
        make_segmenter("auto")
    with pytest.raises(ConfigError):
        GeometricSegmenterConfig(normal_tolerance_deg=95.0)


def test_geometric_segmenter_on_synthetic_points():
    """Floor + wall + two boxes as point sets with exact normals: planes removed, boxes split."""
    vs = 0.02
    g = np.arange(0, 2.0, vs)
    fx, fy = np.meshgrid(g, g, indexing="ij")
    floor = np.column_stack([fx.ravel(), fy.ravel(), np.zeros(fx.size)])
    floor_n = np.tile([0, 0, 1.0], (len(floor), 1))
    wz = np.arange(0, 1.5, vs)
    wx, wzz = np.meshgrid(g, wz, indexing="ij")
    wall = np.column_stack([wx.ravel(), np.zeros(wx.size), wzz.ravel()])
    wall_n = np.tile([0, 1.0, 0], (len(wall), 1))

    def box_points(lo, hi):
        pts, nrm = [], []
        axes = [np.arange(lo[i], hi[i] + 1e-9, vs) for i in range(3)]
        for a in range(3):
            for side, val in ((-1, lo[a]), (1, hi[a])):
                if a == 2 and side < 0:
                    continue  # the bottom rests on the floor
                o = [i for i in range(3) if i != a]
                u, v = np.meshgrid(axes[o[0]], axes[o[1]], indexing="ij")
                p = np.zeros((u.size, 3))
                p[:, o[0]], p[:, o[1]], p[:, a] = u.ravel(), v.ravel(), val
                n = np.zeros((u.size, 3))
                n[:, a] = side
                pts.append(p)
                nrm.append(n)
        return np.concatenate(pts), np.concatenate(nrm)

    a, an = box_points((0.4, 0.6, 0.0), (0.8, 1.0, 0.4))
    b, bn = box_points((1.2, 0.6, 0.0), (1.6, 1.0, 0.3))
    pts = np.concatenate([floor, wall, a, b])
    nrm = np.concatenate([floor_n, wall_n, an, bn])
    cells = np.floor(pts / vs + 1e-6).astype(np.int64)
    labels = GeometricSegmenter().segment_points(pts, cells, nrm, vs)
    n_f, n_w, n_a = len(floor), len(wall), len(a)
    assert (labels[: n_f + n_w] == 0).mean() > 0.99
    la = labels[n_f + n_w : n_f + n_w + n_a]
    lb = labels[n_f + n_w + n_a :]
    assert np.bincount(la).argmax() > 0 and np.bincount(lb).argmax() > 0
    assert np.bincount(la).argmax() != np.bincount(lb).argmax()
    assert (la == np.bincount(la).argmax()).mean() > 0.97  # the box bottoms were given back
    assert (lb == np.bincount(lb).argmax()).mean() > 0.97
