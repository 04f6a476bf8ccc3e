"""Bad layout folders: each is one line naming the file or value and what was expected (exit 2 from the CLI)."""

from __future__ import annotations

import json

import pytest
from layout_helpers import write_replica, write_scannet, write_scannetpp, write_tum

from funart.cli import main
from funart.datasets.rgbd import SequenceOptions, read_sequence
from funart.errors import InputError


def _intr(seq) -> str:
    i = seq.intrinsics
    return f"{i.fx!r},{i.fy!r},{i.cx!r},{i.cy!r}"


def _one_line(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text and "Traceback" not in text
    return text


def test_unknown_folder_lists_every_layout_with_its_files(tmp_path, capsys):
    (tmp_path / "seq").mkdir()
    (tmp_path / "seq" / "notes.txt").write_text("hello")
    with pytest.raises(InputError) as exc:
        read_sequence(tmp_path / "seq")
    text = _one_line(exc)
    for piece in ("funart (sequence.json", "scannet (color/", "scannetpp (", "pose_intrinsic_imu.json", "tum (rgb.txt, depth.txt, groundtruth.txt",
                  "replica (traj.txt"):
        assert piece in text
    assert main(["map", str(tmp_path / "seq"), "--out", str(tmp_path / "map")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not an RGB-D sequence folder of any accepted layout" in err
    with pytest.raises(InputError, match=r"--layout: 'kinect' is not one of funart, scannet"):
        read_sequence(tmp_path / "seq", layout="kinect")


def test_missing_intrinsics(native, tmp_path):
    _, ref, _ = native
    tum = write_tum(ref, tmp_path / "tum")
    with pytest.raises(InputError, match=r"tum: the TUM layout carries no intrinsics; pass --intrinsics freiburg1\|freiburg2\|freiburg3") as exc:
        read_sequence(tum)
    _one_line(exc)
    with pytest.raises(InputError, match=r"--intrinsics freiburg1: calibrated for 640 x 480 images but the images are 80 x 60"):
        read_sequence(tum, SequenceOptions(intrinsics="freiburg1"))
    with pytest.raises(InputError, match=r"--intrinsics: 'nonsense' is neither a calibration name"):
        read_sequence(tum, SequenceOptions(intrinsics="nonsense"))
    scannet = write_scannet(ref, tmp_path / "scannet")
    (scannet / "intrinsic" / "intrinsic_depth.txt").unlink()
    with pytest.raises(InputError, match=r"intrinsic_depth\.txt: missing \(the intrinsics of the depth images"):
        read_sequence(scannet)
    replica = write_replica(ref, tmp_path / "Replica")
    (tmp_path / "Replica" / "cam_params.json").unlink()
    with pytest.raises(InputError, match=r"room0: no cam_params\.json here or in the parent folder; pass --intrinsics"):
        read_sequence(replica)
    seq = read_sequence(replica, SequenceOptions(intrinsics=_intr(ref)))  # the option stands in for the file
    assert seq.reader["depth_scale"] == 6553.5


def test_mismatched_counts(native, tmp_path):
    _, ref, _ = native
    scannet = write_scannet(ref, tmp_path / "scannet")
    (scannet / "depth" / "3.png").unlink()
    with pytest.raises(InputError, match=r"scannet: mismatched frame counts \(color/ 14, depth/ 13, pose/ 14\): depth/ lacks frame 3") as exc:
        read_sequence(scannet)
    _one_line(exc)
    replica = write_replica(ref, tmp_path / "Replica")
    lines = (replica / "traj.txt").read_text().splitlines()
    (replica / "traj.txt").write_text("\n".join(lines[:-2]) + "\n")
    with pytest.raises(InputError, match=r"room0: mismatched frame counts: 14 frames in results/ but 12 poses in traj\.txt"):
        read_sequence(replica)
    scene = write_scannetpp(ref, tmp_path / "scene")
    (scene / "iphone" / "depth" / "frame_000004.png").unlink()
    with pytest.raises(InputError, match=r"iphone: mismatched frame counts \(colour 14, depth/ 13\): depth/ lacks frame_000004"):
        read_sequence(scene)
    poses = json.loads((scene / "iphone" / "pose_intrinsic_imu.json").read_text())
    del poses["frame_000002"]["aligned_pose"]
    (scene / "iphone" / "pose_intrinsic_imu.json").write_text(json.dumps(poses))
    (scene / "iphone" / "depth" / "frame_000004.png").write_bytes((scene / "iphone" / "depth" / "frame_000005.png").read_bytes())
    with pytest.raises(InputError, match=r"frame_000002: missing field 'aligned_pose' \(the raw ARKit 'pose' is in another world"):
        read_sequence(scene)


def test_unassociable_timestamps(native, tmp_path):
    _, ref, _ = native
    tum = write_tum(ref, tmp_path / "tum", rgb_offset_s=0.5)
    with pytest.raises(InputError, match=r"tum: unassociable timestamps: no depth frame has both a colour frame and a ground-truth pose "
                                         r"within 0\.02 s \(depth 1305031102\.000\.\.1305031102\.433, rgb 1305031102\.500") as exc:
        read_sequence(tum, SequenceOptions(intrinsics=_intr(ref)))
    _one_line(exc)
    # a wider window associates them again
    assert len(read_sequence(tum, SequenceOptions(intrinsics=_intr(ref), max_time_diff_s=0.6))) == len(ref)


def test_tum_frames_without_ground_truth_are_left_out_and_counted(native, tmp_path, caplog):
    _, ref, _ = native
    tum = write_tum(ref, tmp_path / "tum")
    lines = (tum / "groundtruth.txt").read_text().splitlines()
    (tum / "groundtruth.txt").write_text("\n".join(lines[:1] + lines[5:]) + "\n")  # no pose for the first two frames
    seq = read_sequence(tum, SequenceOptions(intrinsics=_intr(ref)))
    assert len(seq) == len(ref) - 2 and len(seq.reader["frames_left_out"]) == 2
    assert "2 of 14 depth frames have no colour frame or pose within 0.02 s and are left out" in caplog.text


def test_depth_files_in_other_units_than_the_layout_says(native, tmp_path):
    _, ref, _ = native
    tum = write_tum(ref, tmp_path / "tum", depth_scale=1000.0)  # millimetre PNGs in a TUM folder
    seq = read_sequence(tum, SequenceOptions(intrinsics=_intr(ref)))
    from funart.datasets.rgbd.plausibility import ImplausibleSequenceError, require_plausible

    with pytest.raises(ImplausibleSequenceError, match=r"tum: implausible RGB-D input: depth units: .* with depth scale 1000 \(millimetres: ScanNet, ScanNet\+\+, FunArt; measured ~[\d.]+\) instead of 5000") as exc:
        require_plausible(seq)
    assert "(the TUM layout (5000 per metre))" in _one_line(exc) and "(--force fuses it anyway)" in str(exc.value)
    assert require_plausible(read_sequence(tum, SequenceOptions(intrinsics=_intr(ref), depth_scale=1000.0))).ok
