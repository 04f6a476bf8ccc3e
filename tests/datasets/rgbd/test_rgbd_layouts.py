"""Every accepted layout, written from one virtual capture, reads back into the same reconstruction.

A small box room is captured once and stored in FunArt's layout; the helpers in
``layout_helpers`` rewrite it as a ScanNet export, a ScanNet++ iPhone folder, a TUM RGB-D
sequence (in a Y-up world, 5000 per metre, colour and poses on their own clocks) and a
Replica / NICE-SLAM sequence (in an X-up world, 6553.5 per metre). Each is detected, read and
fused with the same settings as the native folder; the TSDF surfaces must agree within a voxel
and the extracted objects must match.
"""

from __future__ import annotations

import numpy as np
import pytest
from layout_helpers import VOXEL, reconstruct, write_replica, write_scannet, write_scannetpp, write_tum
from scipy.spatial import cKDTree

from funart.datasets.rgbd import LAYOUTS, SequenceOptions, detect_layout, read_sequence
from funart.datasets.rgbd.plausibility import check_plausibility

WRITERS = {
    "scannet": (lambda seq, root: write_scannet(seq, root / "scannet"), {}),
    "scannetpp": (lambda seq, root: write_scannetpp(seq, root / "scannetpp_scene"), {}),
    "tum": (lambda seq, root: write_tum(seq, root / "tum"), {"intrinsics": "INTR"}),
    "replica": (lambda seq, root: write_replica(seq, root / "Replica"), {}),
}


@pytest.mark.parametrize("layout", sorted(WRITERS))
def test_layout_reconstructs_like_native(native, layout):
    root, ref, (ref_tsdf, ref_objects) = native
    write, opts = WRITERS[layout]
    folder = write(ref, root)
    i = ref.intrinsics
    opts = {k: (f"{i.fx!r},{i.fy!r},{i.cx!r},{i.cy!r}" if v == "INTR" else v) for k, v in opts.items()}
    assert detect_layout(folder) == layout
    seq = read_sequence(folder, SequenceOptions(**opts))
    assert seq.reader["layout"] == layout and len(seq) == len(ref)
    assert seq.intrinsics.shape == ref.intrinsics.shape
    np.testing.assert_allclose(seq.intrinsics.K, ref.intrinsics.K, atol=1e-9)
    # the world comes back Z-up and where it was, whatever axes and pose encoding the layout used
    np.testing.assert_allclose(seq.poses, ref.poses, atol=1e-6)
    a, b = seq.frame(3), ref.frame(3)
    np.testing.assert_allclose(a.depth_m, b.depth_m, atol=1e-4)  # unit conversion (0.15 mm steps at most)
    assert np.abs(a.color.astype(int) - b.color.astype(int)).mean() < 6  # JPEG, resampled from a 2x colour image
    assert check_plausibility(seq).ok

    tsdf, objects = reconstruct(seq)
    pts, ref_pts = tsdf.crossings().points, ref_tsdf.crossings().points
    d_ab, _ = cKDTree(ref_pts).query(pts)
    d_ba, _ = cKDTree(pts).query(ref_pts)
    assert np.percentile(d_ab, 99) < VOXEL and np.percentile(d_ba, 99) < VOXEL  # the same surface within a voxel
    assert len(objects) == len(ref_objects) >= 2
    for o in objects:  # the same objects: each matches one of the native map's within a voxel
        err = [np.abs(o.bbox_world - r.bbox_world).max() for r in ref_objects]
        assert min(err) < VOXEL, (layout, o.instance_id, err)


def test_scannet_drops_lost_tracking_frames_and_names_them(native, tmp_path, caplog):
    _, ref, _ = native
    folder = write_scannet(ref, tmp_path / "scannet")
    (folder / "pose" / "5.txt").write_text("-inf -inf -inf -inf\n" * 4)
    seq = read_sequence(folder)
    assert len(seq) == len(ref) - 1 and "5" not in seq.frame_names and seq.reader["frames_left_out"] == ["5"]
    assert "left out 1 of 14 frames" in caplog.text


def test_scannetpp_reads_the_iphone_folder_itself(native, tmp_path):
    _, ref, _ = native
    scene = write_scannetpp(ref, tmp_path / "scene")
    seq = read_sequence(scene / "iphone", layout="scannetpp")
    assert seq.frame_names[0] == "frame_000000" and seq.timestamps_s[1] == pytest.approx(0.1)


def test_tum_interpolates_ground_truth_between_samples(native, tmp_path):
    _, ref, _ = native
    folder = write_tum(ref, tmp_path / "tum", world_up="z")
    lines = (folder / "groundtruth.txt").read_text().splitlines()
    # two samples per frame, 5 ms before and after it, both with its pose; without the one 5 ms before frame 3,
    # frame 3 lies between the sample after frame 2 and the one after frame 3 (33 ms apart)
    first = next(k for k, line in enumerate(lines) if not line.startswith("#"))
    (folder / "groundtruth.txt").write_text("\n".join(lines[: first + 6] + lines[first + 7:]) + "\n")
    i = ref.intrinsics
    seq = read_sequence(folder, SequenceOptions(intrinsics=f"{i.fx!r},{i.fy!r},{i.cx!r},{i.cy!r}", up="z"))
    from scipy.spatial.transform import Rotation, Slerp

    w = (1 / 30.0 - 0.005) / (1 / 30.0)
    R = Slerp([0, 1], Rotation.from_matrix(np.stack([ref.poses[2][:3, :3], ref.poses[3][:3, :3]])))([w]).as_matrix()[0]
    np.testing.assert_allclose(seq.poses[3][:3, :3], R, atol=1e-4)
    np.testing.assert_allclose(seq.poses[3][:3, 3], (1 - w) * ref.poses[2][:3, 3] + w * ref.poses[3][:3, 3], atol=1e-4)
    assert not np.allclose(seq.poses[3], ref.poses[3], atol=1e-3)  # really interpolated
    np.testing.assert_allclose(seq.poses[2], ref.poses[2], atol=1e-6)  # between two samples of its own pose


def test_every_layout_is_registered_with_its_expected_files():
    from funart.commands.sequence_options import LAYOUT_CHOICES

    assert set(LAYOUTS) == {"funart", "scannet", "scannetpp", "tum", "replica"} == set(LAYOUT_CHOICES)
    assert all(lay.expects for lay in LAYOUTS.values())


def test_map_cli_reads_tum_with_intrinsics_from_a_json_file(native, tmp_path, capsys):
    import json

    from funart.cli import main
    from funart.mapping import load_map

    _, ref, _ = native
    tum = write_tum(ref, tmp_path / "tum")
    i = ref.intrinsics
    (tmp_path / "calib.json").write_text(json.dumps({"fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy, "width": i.width, "height": i.height}))
    assert main(["map", str(tum), "--out", str(tmp_path / "map"), "--voxel-size", "0.04", "--intrinsics", str(tmp_path / "calib.json")]) == 0
    assert load_map(tmp_path / "map").frames_integrated == len(ref)
    assert main(["map", str(tum), "--out", str(tmp_path / "map2")]) == 2
    assert "the TUM layout carries no intrinsics" in capsys.readouterr().err


def test_scannetpp_colour_from_the_video(native, tmp_path):
    pytest.importorskip("av")
    from layout_helpers import encode_rgb_video

    _, ref, _ = native
    scene = write_scannetpp(ref, tmp_path / "scene")
    encode_rgb_video(scene / "iphone")
    seq = read_sequence(scene)
    frames = [seq.frame(k) for k in (5, 2, 6)]  # out of order: the decoder reopens the video
    for k, f in zip((5, 2, 6), frames):
        assert np.abs(f.color.astype(int) - ref.frame(k).color.astype(int)).mean() < 8
        np.testing.assert_array_equal(f.depth_m, ref.frame(k).depth_m)
    (scene / "iphone" / "depth" / "frame_000013.png").unlink()
    with pytest.raises(Exception, match=r"depth/ lacks frame_000013"):
        read_sequence(scene)
